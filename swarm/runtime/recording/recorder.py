"""The supervisor's recording of a distributed run, in the core's results format.

States arrive per agent and tick; the recorder keeps them on the tick grid t_k = k * period,
derives the communication graph each tick from the agents' own neighbour lists (an edge is
mutual when both ends list each other), and turns the whole into a swarm.core.run.Run. It also
owns the runtime part of the summary (what arrived, what was lost, the agents' loop health) and
the live metrics messages.

Per state (a thousand robots at 20 Hz: 20 000 a second) it does little: the tick's floats go into
the arrays in one struct.pack_into each, and the neighbour list is kept as it came, per tick and
robot; a tick's lists are folded into its listing (the sorted flat indices i * N + j of "i listed
j", 0-based, ids outside 1..N left out) when something reads the tick, or every few thousand
states. No (ticks, N, N) array is held: a thousand robots' 900 ticks would be 900 MB of them.
The listings are kept by swarm.runtime.recording.listings; mutual edges, components and edge
events are swarm.core.graph's.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from swarm.core.geometry import wrap_angle
from swarm.core.graph import BoolArray, SparseAdjacency, edge_key_events
from swarm.core.run import Run, forward_fill
from swarm.core.schedule import steps_in
from swarm.results import atomic_write, summarise, write_results
from swarm.runtime.protocol.messages import AgentState, Metrics
from swarm.runtime.recording import live
from swarm.runtime.recording.listings import Listings
from swarm.scenario import Scenario
from swarm.scenario.conditions import Violation


class NotWritten(OSError):
    """The results could not be written (a full or read-only disk); `summary` is what they said."""

    def __init__(self, cause: OSError, summary: dict[str, Any]) -> None:
        super().__init__(cause.errno, cause.strerror or str(cause), cause.filename)
        self.cause = cause
        self.summary = summary


#: A state's floats, written at their byte offset in one call: (x, y, theta, e_x, e_y, theta_e) of
#: its tick, (v, omega) of its input tick.
_AT_TICK = struct.Struct("6d")
_INPUT = struct.Struct("2d")


class Recorder:
    def __init__(self, scenario: Scenario, period_s: float) -> None:
        self.scenario = scenario
        self.period_s = period_s
        self.steps = steps_in(scenario.duration_s, period_s) + 1  # recorded ticks k = 0 .. steps - 1
        n = scenario.size
        t, self.n = self.steps, n
        # q, e, theta_e are views of one (t, n, 6) array, v, omega of one (t, n, 2): a state is two writes.
        self._at_tick = np.full((t, n, 6), np.nan)
        self.q = self._at_tick[..., 0:3]
        self.e = self._at_tick[..., 3:5]
        self.theta_e = self._at_tick[..., 5]
        self._inputs = np.full((t, n, 2), np.nan)
        self.v = self._inputs[..., 0]
        self.omega = self._inputs[..., 1]
        self.has_input = np.zeros((t, n), dtype=bool)
        # Inputs other than the law's (v, omega) limited: the safety filter's, a dynamic unicycle's
        # measured velocities (AgentState.input_applied; allocated when the first arrives).
        self.applied: np.ndarray | None = None
        self.safety_active = np.zeros((t, n), dtype=bool) if scenario.safety is not None else None
        self.safety_feasible = np.ones((t, n), dtype=bool) if scenario.safety is not None else None
        # The arrays' memory, written at (k * n + i) per state (a memoryview write is ~20 ns, numpy's ~50-300).
        self._w_tick = self._at_tick.reshape(-1).data.cast("B")
        self._w_input = self._inputs.reshape(-1).data.cast("B")
        self._w_has = self.has_input.reshape(-1).data
        self._w_active = None if self.safety_active is None else self.safety_active.reshape(-1).data
        self._w_feasible = None if self.safety_feasible is None else self.safety_feasible.reshape(-1).data
        self.listings = Listings(t, n)  # what robots listed at each input tick (i used j)
        self.last_seq = [0] * n  # Python ints: a sequence number never overflows an array
        self.seq_gaps = [0] * n
        self.last_of_run: dict[int, AgentState] = {}  # each agent's last state of the run received
        self.cells: dict[tuple[int, int], tuple[int, int]] = {}  # (tick, index) -> cell, partitioned keys
        self.last_tick = [-1] * n  # per agent, the highest tick / input tick recorded (Python ints)
        self.last_input_tick = [-1] * n
        self.events: list[dict[str, Any]] = []
        self.latest: dict[int, AgentState] = {}  # each agent's last state, hellos included
        self.last_pose: dict[int, tuple[float, float, float, float]] = {}  # agent -> x, y, theta, t recorded last
        self._reported_drops: dict[int, int] = {}
        self.completed = -1
        self._edges: NDArray[np.int64] | None = None  # the mutual graph of the last complete tick (edge_keys)
        self.gains = scenario.formation_gains()

    def retune(self, scenario: Scenario) -> None:
        """A new reference or gains from now on (metrics use the gains in force)."""
        self.scenario = scenario
        self.gains = scenario.formation_gains()

    def new_epoch(self, agent: int) -> None:
        """The agent restarted (a new liveliness token): its sequence numbers start again."""
        if 1 <= agent <= self.n:
            self.last_seq[agent - 1] = 0

    def resume(self) -> list[tuple[int, float, float, float, float]]:
        """Reference.resume: each robot's last recorded pose (agent, x, y, theta, t)."""
        return [(a, *pose) for a, pose in sorted(self.last_pose.items())]

    def receive(self, s: AgentState) -> dict[str, int] | None:
        """File a state from agent s.agent (a hello, tick < 0, only counts as its latest state);
        return its drop counters if their total grew since last reported, else None."""
        self.latest[s.agent] = s
        if s.tick >= 0:
            self.add(s)
        if not s.dropped:  # a total of 0 never grew
            return None
        total = sum(s.dropped.values())
        if total <= self._reported_drops.get(s.agent, 0):
            return None
        self._reported_drops[s.agent] = total
        return dict(s.dropped)

    def add(self, s: AgentState) -> None:
        """Record a state of agent s.agent (1 .. N): a later one for the same tick overwrites."""
        agent = s.agent
        i = agent - 1
        seq, last = s.seq, self.last_seq[i]
        if last and seq > last + 1:
            self.seq_gaps[i] += seq - last - 1
        if seq > last:
            self.last_seq[i] = seq
        k = s.tick
        if k >= 0:
            pose = self.last_pose.get(agent)
            if pose is None or s.t >= pose[3]:
                self.last_pose[agent] = (s.x, s.y, s.theta, s.t)
        self.last_of_run[agent] = s  # its counters and loop health: read at the summary, not per state
        steps, n = self.steps, self.n
        if 0 <= k < steps:
            if s.cell is not None:
                self.cells[(k, i)] = (s.cell[0], s.cell[1])
            _AT_TICK.pack_into(self._w_tick, (k * n + i) * 48, s.x, s.y, s.theta, s.e_x, s.e_y, s.theta_e)
            if k > self.last_tick[i]:
                self.last_tick[i] = k
        k = s.input_tick
        if 0 <= k < steps:
            at = k * n + i
            _INPUT.pack_into(self._w_input, at * 16, s.v, s.omega)
            self._w_has[at] = True
            if len(s.input_applied) == 2:
                if self.applied is None:
                    self.applied = np.full((self.steps, self.n, 2), np.nan)
                self.applied[k, i] = s.input_applied
            if self._w_active is not None and self._w_feasible is not None:
                self._w_active[at], self._w_feasible[at] = s.safety_active, s.safety_feasible
            self.listings.put(k, i, s.neighbours)  # replaces an earlier state's list of the same tick
            if k > self.last_input_tick[i]:
                self.last_input_tick[i] = k

    def listing(self, k: int) -> BoolArray:
        """(N, N): what each robot listed at tick k (i used j; ids outside 1 .. N left out)."""
        return self.listings.listing(k)

    def mutual(self, k: int) -> BoolArray:
        """The communication graph of tick k: the edges both ends listed."""
        return self.listings.mutual(k)

    def complete(self, k: int) -> list[dict[str, Any]]:
        """Mark ticks up to k complete; return the edge events they produced."""
        out: list[dict[str, Any]] = []
        last = min(k, self.steps - 1)
        self.listings.fold(self.completed + 1, last)
        while self.completed < last:
            self.completed += 1
            edges = self.listings.edge_keys(self.completed)  # O(edges): N x N scans cost ms at N = 1000
            out += edge_key_events(self.completed * self.period_s, self._edges, edges, self.n)
            self._edges = edges
        self.events.extend(out)
        return out

    def snapshot(self, k: int) -> dict[str, Any]:
        """Live metrics at tick k from what has arrived (swarm.runtime.recording.live.snapshot)."""
        return live.snapshot(self, k)

    def metrics(self, k: int, alive: Collection[int], dropped_by_supervisor: Mapping[str, int], mode: str) -> Metrics:
        """The live Metrics message of tick k (swarm.runtime.recording.live.metrics)."""
        return live.metrics(self, k, alive, dropped_by_supervisor, mode)

    def write_neighbours(self, path: Path) -> None:
        """neighbours.csv (Listings.write_csv)."""
        self.listings.write_csv(path, self.has_input, self.cells, self.period_s)

    def asymmetric_samples(self) -> int:
        """Ticks x pairs where one end listed the other and not the reverse (only ticks with both inputs)."""
        total = 0
        for k, one_sided in self.listings.one_sided():  # a listing row is only there with its input
            total += int(self.has_input[k, one_sided % self.n].sum())
        return total

    @property
    def ticks_recorded(self) -> int:
        """Ticks 0 .. the last one any agent reported a state for."""
        return max(self.last_tick) + 1

    def present(self) -> np.ndarray:
        """(ticks_recorded, N): which states actually arrived (the rest are forward-filled)."""
        return ~np.isnan(self.q[: max(self.ticks_recorded, 1), :, 0])

    def runtime_summary(
        self, stopped: str, dropped_by_supervisor: Mapping[str, int], extra: Mapping[str, Any] | None = None
    ) -> dict[str, Any]:
        """summary["runtime"]: why the run stopped, what arrived and what was lost, the loops' health;
        `extra` (the supervisor's: lost agents, refusals, segments, ...) is added as it is."""
        if self.ticks_recorded == 0:
            return {"stopped": stopped, "ticks_recorded": 0, **(extra or {})}
        return {
            "period_s": self.period_s,
            "stopped": stopped,
            "ticks_recorded": self.ticks_recorded,
            "ticks_planned": int(self.steps),
            "samples_missing": int((~self.present()).sum()),
            "sequence_gaps": {str(i + 1): int(g) for i, g in enumerate(self.seq_gaps)},
            "asymmetric_edge_samples": self.asymmetric_samples(),
            "dropped_by_agents": {str(a): dict(s.dropped) for a, s in sorted(self.last_of_run.items())},
            "dropped_by_supervisor": dict(dropped_by_supervisor),
            "loop": {str(a): loop_health(s) for a, s in sorted(self.last_of_run.items())},
            **(extra or {}),
        }

    def to_run(self) -> tuple[Run, np.ndarray]:
        """The recording as a Run (gaps forward-filled) and the mask of samples actually received."""
        last = max(self.ticks_recorded, 1) - 1
        present = self.present()
        q = forward_fill(self.q[: last + 1])
        e = forward_fill(self.e[: last + 1])
        th_e = forward_fill(self.theta_e[: last + 1])
        v = forward_fill(self.v[: last + 1])
        w = forward_fill(self.omega[: last + 1])
        adj = self.adjacency(last + 1)
        t = np.asarray(np.arange(last + 1) * self.period_s, dtype=np.float64)
        v_app, w_app = self.scenario.limits.actuator_limits().apply(v, w)  # agents publish what the law commanded
        if self.applied is not None:  # ... and what the safety filter let through, where it did
            got = forward_fill(self.applied[: last + 1])
            has = ~np.isnan(got[..., 0])
            v_app, w_app = np.where(has, got[..., 0], v_app), np.where(has, got[..., 1], w_app)
        safety = {}
        if self.safety_active is not None and self.safety_feasible is not None:
            safety = {
                "safety_active": self.safety_active[: last + 1].copy(),
                "safety_feasible": self.safety_feasible[: last + 1].copy(),
            }
        p_d = q[..., :2] + e
        theta_d = wrap_angle(q[..., 2] + th_e)
        run = Run(
            t=t,
            q=q,
            p_d=p_d,
            theta_d=theta_d,
            e=e,
            theta_e=th_e,
            v=v,
            omega=w,
            v_applied=v_app,
            omega_applied=w_app,
            adjacency=adj,
            events=list(self.events),
            **safety,
        )
        return run, present

    def adjacency(self, ticks: int) -> BoolArray | SparseAdjacency:
        """Run.adjacency of ticks 0 .. ticks - 1 (Listings.adjacency)."""
        return self.listings.adjacency(ticks)

    def write(
        self,
        out_dir: Path,
        mode: str,
        stopped: str,
        dropped_by_supervisor: Mapping[str, int],
        violations: Sequence[Violation] = (),
        extra: Mapping[str, Any] | None = None,
    ) -> dict[str, Any]:
        """Write the results (also of an interrupted run) and return the summary: neighbours.csv,
        trajectory.csv, events.jsonl, scenario.json and last summary.json, each atomically (a
        temporary file renamed); only summary.json if no state arrived. Raises NotWritten (an OSError,
        with the summary) if the disk refuses: files already written are whole, the rest are not there."""
        runtime = self.runtime_summary(stopped, dropped_by_supervisor, extra)
        summary: dict[str, Any] = {"scenario": self.scenario.name, "mode": mode, "runtime": runtime}
        recorded = self.to_run() if self.ticks_recorded > 0 else None
        if recorded is not None:
            summary = {**summarise(recorded[0], self.scenario, mode, list(violations)), "runtime": runtime}
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
            if recorded is not None:
                atomic_write(out_dir / "neighbours.csv", self.write_neighbours)
                write_results(recorded[0], self.scenario, summary, out_dir, present=recorded[1])
            else:
                atomic_write(out_dir / "summary.json", lambda p: p.write_text(json.dumps(summary, indent=2) + "\n"))
        except OSError as exc:
            raise NotWritten(exc, summary) from exc
        return summary


def loop_health(s: AgentState) -> dict[str, float]:
    """An agent's loop and delivery health, as its state says."""
    return {
        "period_s": s.loop_period_s,
        "deadline_misses": s.deadline_misses,
        "nbr_age_max_s": s.nbr_age_max_s,
        "rx_latency_p50_s": s.rx_latency_p50_s,
        "rx_latency_p99_s": s.rx_latency_p99_s,
        "rx_rate_hz": s.rx_rate_hz,
        "nbr_age_p99_s": s.nbr_age_p99_s,
        "degree_exceeded": s.degree_exceeded,
        "ticks": s.tick + 1,
    }
