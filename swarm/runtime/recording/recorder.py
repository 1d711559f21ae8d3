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
The listings' functions and SparseAdjacency are in swarm.runtime.recording.listings.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_array
from scipy.sparse.csgraph import connected_components

from swarm.core.geometry import wrap_angle
from swarm.core.graph import BoolArray
from swarm.core.metrics import LARGE_N, closest_pair, formation_index, lyapunov_on_edges
from swarm.core.run import Run, forward_fill
from swarm.core.schedule import steps_in
from swarm.io.results import atomic_write, summarise, write_results
from swarm.runtime.protocol.messages import AgentState, Metrics
from swarm.runtime.recording.listings import SparseAdjacency, edge_key_events, fold_listing, listed_both, mutual_entries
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
#: Neighbour lists kept as they came (not yet folded into their ticks' listings) at most.
FOLD_EVERY = 8192
#: The largest N x N of the lookup table listed_both is given (16 MB: 4096 robots).
SCRATCH_MAX = 2**24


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
        # listed[k]: what robots listed at input tick k, as sorted flat indices i * n + j (i used j);
        # _listed_new[k][i]: robot i's neighbour ids (1-based, as received) not yet folded into listed[k].
        self._key = np.dtype(np.int32) if n * n < 2**31 else np.dtype(np.int64)
        self._listed: list[NDArray[np.int64] | None] = [None] * t
        self._listed_new: dict[int, dict[int, Sequence[int]]] = {}
        self._unfolded = 0
        self._scratch = np.zeros(n * n, dtype=bool) if n * n <= SCRATCH_MAX else None  # for listed_both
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
        self._gains = scenario.formation_gains()

    def retune(self, scenario: Scenario) -> None:
        """A new reference or gains from now on (metrics use the gains in force)."""
        self.scenario = scenario
        self._gains = scenario.formation_gains()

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
            new = self._listed_new.get(k)
            if new is None:
                new = self._listed_new[k] = {}
            new[i] = s.neighbours  # replaces an earlier state's list of the same tick
            if k > self.last_input_tick[i]:
                self.last_input_tick[i] = k
            self._unfolded += 1
            if self._unfolded >= FOLD_EVERY:
                self._fold()

    def _fold(self, first: int = 0, last: int | None = None) -> None:
        """Fold the neighbour lists received for ticks first .. last (None: all) into the listings."""
        due = [k for k in self._listed_new if first <= k and (last is None or k <= last)]
        for k in due:
            rows = self._listed_new.pop(k)
            self._unfolded -= len(rows)
            self._listed[k] = fold_listing(self._listed[k], rows, self.n).astype(self._key, copy=False)

    def _listing(self, k: int) -> NDArray[np.int64]:
        """listed[k] (folded), as int64 flat indices i * n + j."""
        k = range(self.steps)[k]  # negative ticks count from the end, as an array's index would
        self._fold(k, k)
        keys = self._listed[k]
        return np.empty(0, dtype=np.int64) if keys is None else keys.astype(np.int64, copy=False)

    def listing(self, k: int) -> BoolArray:
        """(N, N): what each robot listed at tick k (i used j; ids outside 1 .. N left out)."""
        out = np.zeros(self.n * self.n, dtype=bool)
        out[self._listing(k)] = True
        return out.reshape(self.n, self.n)

    def mutual(self, k: int) -> BoolArray:
        """The communication graph of tick k: the edges both ends listed."""
        out = np.zeros(self.n * self.n, dtype=bool)
        out[mutual_entries(self._listing(k), self.n, self._scratch)] = True
        return out.reshape(self.n, self.n)

    def _edge_keys(self, k: int) -> NDArray[np.int64]:
        """Tick k's undirected edges (i < j, 0-based) as sorted i * n + j: what
        swarm.core.graph.mutual_pairs gives of its listing, in sorted order."""
        both = mutual_entries(self._listing(k), self.n, self._scratch)
        i, j = np.divmod(both, self.n)
        return both[i < j]

    def complete(self, k: int) -> list[dict[str, Any]]:
        """Mark ticks up to k complete; return the edge events they produced."""
        out: list[dict[str, Any]] = []
        last = min(k, self.steps - 1)
        self._fold(self.completed + 1, last)
        while self.completed < last:
            self.completed += 1
            edges = self._edge_keys(self.completed)  # O(edges): N x N scans cost ms at N = 1000
            out += edge_key_events(self.completed * self.period_s, self._edges, edges, self.n)
            self._edges = edges
        self.events.extend(out)
        return out

    def snapshot(self, k: int) -> dict[str, Any]:
        """Live metrics at tick k from what has arrived (agents without data are left out). On the
        graph's edges and all pairs' distances once (pdist): a thousand robots cost a few ms, not the
        N x N arrays' hundreds (the results' metrics are computed from the whole run at the end)."""
        k = max(0, min(k, self.steps - 1))
        have = ~np.isnan(self.q[k, :, 0])
        idx = np.flatnonzero(have)
        l = self.scenario.reference.shape.evaluate(np.array([k * self.period_s])).l[0]
        i_e, j_e = np.divmod(self._edge_keys(k), self.n)
        edges = list(zip(i_e.tolist(), j_e.tolist(), strict=True))  # sorted
        local = np.full(self.n, -1)
        local[idx] = np.arange(idx.size)
        pairs = np.array([(local[i], local[j]) for i, j in edges if have[i] and have[j]], dtype=np.int64)
        pairs = pairs.reshape(-1, 2)
        a, b = np.concatenate((pairs[:, 0], pairs[:, 1])), np.concatenate((pairs[:, 1], pairs[:, 0]))
        i_val = float(formation_index(self.q[k, idx, :2], l[idx])) if idx.size > 1 else 0.0
        law, g = self.scenario.law, self._gains
        c_pair = g.pair_sigma[idx[a], idx[b]]
        e, th = self.e[k, idx], self.theta_e[k, idx]
        v_val = lyapunov_on_edges(law, e, th, g.c_e[idx], a, b, c_pair) if idx.size else 0.0
        comps = component_count(idx.size, pairs) if idx.size else 0
        d_min, pair = closest_pair(self.q[k, idx, :2])
        return {
            "min_distance_m": d_min,
            "min_pair": [int(idx[j]) + 1 for j in pair],
            "t": k * self.period_s,
            "tick": k,
            "I": i_val,
            "V": v_val,
            "components": comps,
            "edges": [(i + 1, j + 1) for i, j in edges],
            "e_norm": {str(i + 1): float(np.linalg.norm(self.e[k, i])) for i in idx},
        }

    def write_neighbours(self, path: Path) -> None:
        """neighbours.csv: t,agent,neighbours,cell.

        neighbours: the space-separated ids agent coupled with at tick t; cell: "cx cy", the cell
        it listened around at t (partitioned key space only, else empty).
        """
        self._fold()
        n = self.n
        with path.open("w") as fh:
            fh.write("t,agent,neighbours,cell\n")
            for k in np.flatnonzero(self.has_input.any(axis=1)).tolist():
                keys = self._listing(k)
                rows, cols = np.divmod(keys, n)
                ids = (cols + 1).astype(str).tolist()
                bounds = np.searchsorted(rows, np.arange(n + 1)).tolist()  # robot i's ids: [bounds[i], bounds[i + 1])
                t = f"{k * self.period_s:.9f}"
                lines = []
                for i in np.flatnonzero(self.has_input[k]).tolist():
                    c = self.cells.get((k, i))
                    cell = f"{c[0]} {c[1]}" if c else ""
                    lines.append(f"{t},{i + 1},{' '.join(ids[bounds[i] : bounds[i + 1]])},{cell}\n")
                fh.write("".join(lines))

    def asymmetric_samples(self) -> int:
        """Ticks x pairs where one end listed the other and not the reverse (only ticks with both inputs)."""
        self._fold()
        total = 0
        for k, keys in enumerate(self._listed):
            if keys is None or not keys.size:
                continue
            keys = keys.astype(np.int64, copy=False)
            one_sided = keys[~listed_both(keys, self.n, self._scratch)]  # a listing row is only there with its input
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

    def metrics(self, k: int, alive: Collection[int], dropped_by_supervisor: Mapping[str, int], mode: str) -> Metrics:
        """The live Metrics message of tick k; loop health and drops from each agent's latest state."""
        snap, latest = self.snapshot(k), self.latest
        dropped = dict(dropped_by_supervisor)
        for s in latest.values():
            for reason, n in s.dropped.items():
                dropped[reason] = dropped.get(reason, 0) + n
        return Metrics(
            t=snap["t"],
            tick=k,
            alive=sorted(alive),
            I=snap["I"],
            V=snap["V"],
            components=snap["components"],
            edges=snap["edges"],
            e_norm=snap["e_norm"],
            loop_period_s={str(a): s.loop_period_s for a, s in latest.items()},
            deadline_misses={str(a): s.deadline_misses for a, s in latest.items()},
            nbr_age_max_s={str(a): s.nbr_age_max_s for a, s in latest.items()},
            dropped=dropped,
            progress=min(1.0, k / max(1, self.steps - 1)),
            mode=mode,
            min_distance_m=snap["min_distance_m"],
            min_pair=snap["min_pair"],
            safety_active=sorted(a for a, s in latest.items() if s.safety_active),
        )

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
        """Run.adjacency of ticks 0 .. ticks - 1: the mutual graphs, (ticks, N, N). Dense up to
        LARGE_N robots; above, a SparseAdjacency (each tick's (N, N) built when indexed), which is
        all the results need there (swarm.io.results goes per sample past LARGE_N)."""
        self._fold()
        n = self.n
        entries = [mutual_entries(self._listing(k), n, self._scratch) for k in range(ticks)]
        if n > LARGE_N:
            return SparseAdjacency(n, entries)
        return np.asarray(SparseAdjacency(n, entries))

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


def component_count(n: int, pairs: np.ndarray) -> int:
    """Connected components of n robots joined by the undirected edges `pairs` (E, 2)."""
    graph = coo_array((np.ones(pairs.shape[0], dtype=bool), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return int(connected_components(graph, directed=False)[0])
