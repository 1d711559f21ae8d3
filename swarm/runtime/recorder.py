"""The supervisor's recording of a distributed run, in the core's results format.

States arrive per agent and tick; the recorder keeps them on the tick grid t_k = k * period,
derives the communication graph each tick from the agents' own neighbour lists (an edge is
mutual when both ends list each other), and turns the whole into a swarm.core.run.Run. It also
owns the runtime part of the summary (what arrived, what was lost, the agents' loop health) and
the live metrics messages.
"""

from __future__ import annotations

import json
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.sparse import coo_array
from scipy.sparse.csgraph import connected_components

from swarm.core.geometry import wrap_angle
from swarm.core.graph import BoolArray, mutual, mutual_pairs, pair_events
from swarm.core.metrics import closest_pair, formation_index, lyapunov_on_edges
from swarm.core.run import Run, forward_fill
from swarm.core.schedule import steps_in
from swarm.io.results import atomic_write, summarise, write_results
from swarm.runtime.messages import AgentState, Metrics
from swarm.scenario import Scenario
from swarm.scenario.conditions import Violation


class NotWritten(OSError):
    """The results could not be written (a full or read-only disk); `summary` is what they said."""

    def __init__(self, cause: OSError, summary: dict[str, Any]) -> None:
        super().__init__(cause.errno, cause.strerror or str(cause), cause.filename)
        self.cause = cause
        self.summary = summary


class Recorder:
    def __init__(self, scenario: Scenario, period_s: float) -> None:
        self.scenario = scenario
        self.period_s = period_s
        self.steps = steps_in(scenario.duration_s, period_s) + 1  # recorded ticks k = 0 .. steps - 1
        n = scenario.size
        t, self.n = self.steps, n
        self.q = np.full((t, n, 3), np.nan)
        self.e = np.full((t, n, 2), np.nan)
        self.theta_e = np.full((t, n), np.nan)
        self.v = np.full((t, n), np.nan)
        self.omega = np.full((t, n), np.nan)
        self.listed = np.zeros((t, n, n), dtype=bool)  # listed[k, i, j]: i used j at tick k
        self.has_input = np.zeros((t, n), dtype=bool)
        # Inputs other than the law's (v, omega) limited: the safety filter's, a dynamic unicycle's
        # measured velocities (AgentState.input_applied; allocated when the first arrives).
        self.applied: np.ndarray | None = None
        self.safety_active = np.zeros((t, n), dtype=bool) if scenario.safety is not None else None
        self.safety_feasible = np.ones((t, n), dtype=bool) if scenario.safety is not None else None
        self.last_seq = [0] * n  # Python ints: a sequence number never overflows an array
        self.seq_gaps = [0] * n
        self.last_of_run: dict[int, AgentState] = {}  # each agent's last state of the run received
        self.cells: dict[tuple[int, int], tuple[int, int]] = {}  # (tick, index) -> cell, partitioned keys
        self.last_tick = np.full(n, -1)
        self.last_input_tick = np.full(n, -1)
        self.events: list[dict[str, Any]] = []
        self.latest: dict[int, AgentState] = {}  # each agent's last state, hellos included
        self.last_pose: dict[int, tuple[float, float, float, float]] = {}  # agent -> x, y, theta, t recorded last
        self._reported_drops: dict[int, int] = {}
        self.completed = -1
        self._edges: set[tuple[int, int]] | None = None  # the mutual graph of the last complete tick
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
        total = sum(s.dropped.values())
        if total <= self._reported_drops.get(s.agent, 0):
            return None
        self._reported_drops[s.agent] = total
        return dict(s.dropped)

    def add(self, s: AgentState) -> None:
        i = s.agent - 1
        if self.last_seq[i] and s.seq > self.last_seq[i] + 1:
            self.seq_gaps[i] += s.seq - self.last_seq[i] - 1
        self.last_seq[i] = max(self.last_seq[i], s.seq)
        pose = self.last_pose.get(s.agent)
        if s.tick >= 0 and (pose is None or s.t >= pose[3]):
            self.last_pose[s.agent] = (s.x, s.y, s.theta, s.t)
        self.last_of_run[s.agent] = s  # its counters and loop health: read at the summary, not per state
        if 0 <= s.tick < self.steps:
            if s.cell is not None:
                self.cells[(s.tick, i)] = (s.cell[0], s.cell[1])
            self.q[s.tick, i] = (s.x, s.y, s.theta)
            self.e[s.tick, i] = (s.e_x, s.e_y)
            self.theta_e[s.tick, i] = s.theta_e
            self.last_tick[i] = max(self.last_tick[i], s.tick)
        if 0 <= s.input_tick < self.steps:
            k = s.input_tick
            self.v[k, i], self.omega[k, i] = s.v, s.omega
            self.has_input[k, i] = True
            if len(s.input_applied) == 2:
                if self.applied is None:
                    self.applied = np.full((self.steps, self.n, 2), np.nan)
                self.applied[k, i] = s.input_applied
            if self.safety_active is not None and self.safety_feasible is not None:
                self.safety_active[k, i], self.safety_feasible[k, i] = s.safety_active, s.safety_feasible
            self.listed[k, i] = False
            for j in s.neighbours:
                if 1 <= j <= self.n:
                    self.listed[k, i, j - 1] = True
            self.last_input_tick[i] = max(self.last_input_tick[i], k)

    def mutual(self, k: int) -> BoolArray:
        """The communication graph of tick k: the edges both ends listed."""
        return mutual(self.listed[k])

    def complete(self, k: int) -> list[dict[str, Any]]:
        """Mark ticks up to k complete; return the edge events they produced."""
        out: list[dict[str, Any]] = []
        while self.completed < min(k, self.steps - 1):
            self.completed += 1
            edges = mutual_pairs(self.listed[self.completed])  # O(edges): N x N scans cost ms at N = 1000
            out += pair_events(self.completed * self.period_s, self._edges, edges)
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
        edges = sorted(mutual_pairs(self.listed[k]))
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
        with path.open("w") as fh:
            fh.write("t,agent,neighbours,cell\n")
            for k, i in zip(*np.nonzero(self.has_input), strict=True):
                ids = " ".join(str(j + 1) for j in np.flatnonzero(self.listed[k, i]))
                c = self.cells.get((int(k), int(i)))
                cell = f"{c[0]} {c[1]}" if c else ""
                fh.write(f"{k * self.period_s:.9f},{i + 1},{ids},{cell}\n")

    def asymmetric_samples(self) -> int:
        """Ticks x pairs where one end listed the other and not the reverse (only ticks with both inputs)."""
        total = 0
        for k in _chunks(self.listed.shape[0], self.listed.shape[1]):  # (ticks, N, N) temporaries stay small
            has = self.has_input[k]
            both = has[:, :, None] & has[:, None, :]
            listed = self.listed[k]
            total += int((listed & ~mutual(listed) & both).sum())
        return total

    @property
    def ticks_recorded(self) -> int:
        """Ticks 0 .. the last one any agent reported a state for."""
        return int(self.last_tick.max()) + 1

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
        adj = np.empty((last + 1, *self.listed.shape[1:]), dtype=bool)
        for k in _chunks(last + 1, self.listed.shape[1]):
            adj[k] = mutual(self.listed[k])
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


def _chunks(ticks: int, n: int, budget: int = 4_000_000) -> list[slice]:
    """Slices of ticks holding at most `budget` pairs (ticks x N x N) each."""
    step = max(1, budget // max(1, n * n))
    return [slice(k, min(ticks, k + step)) for k in range(0, ticks, step)]
