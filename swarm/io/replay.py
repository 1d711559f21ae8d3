"""Replay of a recorded run, or a simulation just made, in Rerun with the live dashboard's layout.

`replay(run_dir)` reads a results directory (swarm/io/recorded.py: simulated or launched alike) and
`stream_simulation(run, scenario)` takes a swarm.sim Run; both turn the run into the batches the
live dashboard's model hands its sink (swarm/io/dashboard/batch.py) and write them through the same
RerunSink, so the entities, styles and blueprint are the live dashboard's (listed in
swarm/io/dashboard/sink.py). Everything goes out as time columns: a formation of up to
PER_ROBOT_MAX robots is one batch (a few send_columns per entity for the whole run); a larger one
is summarised per WINDOW_S of mission time, as the live dashboard does per take.
"""

from __future__ import annotations

import collections
import os
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import rerun as rr

from swarm.core.geometry import FloatArray
from swarm.core.graph import component_count
from swarm.core.metrics import formation_index, max_coordination_error
from swarm.core.reference.trajectory import centre_state
from swarm.core.run import Run
from swarm.exceptions import SwarmError
from swarm.io.dashboard.batch import (
    SAFETY_ACTIVE,
    SAFETY_INFEASIBLE,
    SAFETY_OFF,
    Batch,
    CoordinationRows,
    GraphFrame,
    Layout,
    MetricRows,
    RobotRows,
    SummaryRow,
    TextRow,
)
from swarm.io.dashboard.model import GRAPH_EVERY_S, PER_ROBOT_MAX, WARN_EVENTS, scene_extent
from swarm.io.dashboard.sink import RerunSink
from swarm.io.links import LinkHistory, link_history
from swarm.io.recorded import Recorded, load_recorded
from swarm.results import lyapunov_series
from swarm.scenario import Scenario

WINDOW_S = 0.25  # a large formation's batch: one summary row of every robot per this much mission time
VIEWER_PORT = 9876  # Rerun's default: a viewer already listening there gets the recording


@dataclass(frozen=True)
class ReplaySummary:
    """What a replay logged: rows per entity path on the mission timeline, the static entities,
    the robot samples replayed and where the recording was saved (None: only to a viewer)."""

    rows: dict[str, int]
    static: frozenset[str]
    robots: int
    samples: int
    duration_s: float
    saved: Path | None


class _Counting:
    """A RecordingStream that counts the rows it is given per entity (its own count of the replay)."""

    def __init__(self, rec: rr.RecordingStream) -> None:
        self.rec = rec
        self.rows: collections.Counter[str] = collections.Counter()
        self.static: set[str] = set()

    def send_columns(self, entity: str, indexes: Any, columns: Any, **kw: Any) -> None:
        self.rows["/" + entity] += len(indexes[0].as_arrow_array())
        self.rec.send_columns(entity, indexes=indexes, columns=columns, **kw)

    def log(self, entity: str, *args: Any, static: bool = False, **kw: Any) -> None:
        if static:
            self.static.add("/" + entity)
        else:
            self.rows["/" + entity] += 1
        self.rec.log(entity, *args, static=static, **kw)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.rec, name)


def _safety_codes(run: Run) -> np.ndarray:
    """(T, N) SAFETY_* codes of a run that recorded its safety filter; all SAFETY_OFF otherwise."""
    codes = np.full(run.q.shape[:2], SAFETY_OFF, dtype=np.int8)
    if run.safety_active is not None:
        codes[run.safety_active] = SAFETY_ACTIVE
        if run.safety_feasible is not None:
            codes[~run.safety_feasible] = SAFETY_INFEASIBLE
    return codes


def event_rows(events: list[dict[str, Any]]) -> list[TextRow]:
    """The event log's lines, as the live dashboard writes them: kind, agents, the rest as k=v."""
    rows = []
    for ev in events:
        detail = ", ".join(f"{k}={v}" for k, v in ev.items() if k not in ("t", "kind", "agents"))
        text = f"{ev.get('kind')} {list(ev.get('agents', []))} {detail}".strip()
        rows.append(TextRow(float(ev.get("t", 0.0)), text, "WARN" if ev.get("kind") in WARN_EVENTS else "INFO"))
    return rows


class RunBatches:
    """A whole run as the dashboard's batches (the live model's output, computed from arrays)."""

    def __init__(
        self,
        run: Run,
        scenario: Scenario,
        mode: str,
        present: np.ndarray | None = None,
        filter_active: FloatArray | None = None,
    ) -> None:
        self.run, self.scenario, self.mode = run, scenario, mode
        t = run.t
        self.present = np.ones(run.q.shape[:2], dtype=bool) if present is None else present
        period = float(scenario.dt_s)
        self.tick = np.rint(t / period).astype(np.int64)
        self.extent = scene_extent(scenario)
        self.d_s = None if scenario.safety is None else float(scenario.safety.safety_distance_m)
        self.links: LinkHistory = link_history(t, run.adjacency)
        self.safety = _safety_codes(run)
        self.filter_active = filter_active

    @property
    def large(self) -> bool:
        return self.run.size > PER_ROBOT_MAX

    def layout(self) -> Layout:
        s = self.scenario
        path = centre_state(s.reference.trajectory, np.linspace(0.0, s.duration_s, max(2, int(s.duration_s * 10)))).p
        return Layout(self.run.size, self.extent, path, True, self.d_s)

    def robot(self, i: int, k: slice) -> RobotRows | None:
        """Robot i's (0-based) recorded samples in the sample range k."""
        r, on = self.run, self.present[k, i]
        if not on.any():
            return None
        nan = np.full(int(on.sum()), np.nan)
        return RobotRows(
            r.t[k][on], self.tick[k][on], r.q[k, i, :2][on], r.q[k, i, 2][on], r.e[k, i][on], nan, nan,
            self.safety[k, i][on],
        )  # fmt: skip

    def everyone(self, k: slice) -> RobotRows | None:
        """A large formation: every robot's samples in k together, ordered by time."""
        parts = [p for i in range(self.run.size) if (p := self.robot(i, k)) is not None]
        if not parts:
            return None
        cat = {f: np.concatenate([getattr(p, f) for p in parts]) for f in RobotRows.__dataclass_fields__}
        order = np.argsort(cat["t"], kind="stable")
        return RobotRows(**{f: a[order] for f, a in cat.items()})

    def summary(self, k: int) -> SummaryRow | None:
        """A large formation at sample k: the robots recorded there."""
        on = self.present[k]
        if not on.any():
            return None
        norms = np.hypot(self.run.e[k, on, 0], self.run.e[k, on, 1])
        return SummaryRow(
            float(self.run.t[k]), int(self.tick[k]), np.flatnonzero(on) + 1, self.run.q[k, on, :2],
            self.run.q[k, on, 2], self.safety[k, on], float(norms.max()), float(np.median(norms)),
            np.nan, np.nan, np.nan,
        )  # fmt: skip

    def coordination(self) -> CoordinationRows:
        r = self.run
        centre = centre_state(self.scenario.reference.trajectory, r.t).p
        return CoordinationRows(r.t, self.tick, max_coordination_error(r.e), centre)

    def graph_samples(self) -> np.ndarray:
        """The samples a graph frame is drawn at: each change, and at least every GRAPH_EVERY_S."""
        t = self.run.t
        every = np.searchsorted(t, np.arange(float(t[0]), float(t[-1]) + 1e-9, GRAPH_EVERY_S) - 1e-9)
        return np.unique(np.concatenate((self.links.change_index, every[every < t.size])))

    def graphs(self) -> list[GraphFrame]:
        q = self.run.q
        frames = []
        for k in self.graph_samples().tolist():
            edges = tuple(sorted(self.links.at(k)))
            seg = np.array([[q[k, a - 1, :2], q[k, b - 1, :2]] for a, b in edges], dtype=float).reshape(-1, 2, 2)
            frames.append(GraphFrame(float(self.run.t[k]), int(self.tick[k]), edges, seg))
        return frames

    def metrics(self) -> MetricRows:
        r, s = self.run, self.scenario
        n_t = r.t.size
        index = formation_index(r.q[..., :2], s.reference.shape.evaluate(r.t).l)
        try:
            v = lyapunov_series(r, s)[0]
        except (ValueError, AssertionError, TypeError, AttributeError, NotImplementedError):  # a law without a V
            v = np.full(n_t, np.nan)
        components = np.zeros(n_t)
        bounds = [*self.links.change_index.tolist(), n_t]
        for c, links in enumerate(self.links.graphs):
            pairs = np.array(sorted(links), dtype=np.int64).reshape(-1, 2) - 1
            components[bounds[c] : bounds[c + 1]] = component_count(r.size, pairs[:, 0], pairs[:, 1])
        d_min = r.proximity()[0] if r.min_distance is None else r.min_distance
        if self.filter_active is not None:
            active = self.filter_active
        elif r.safety_active is not None:
            active = r.safety_active.sum(axis=1).astype(float)
        else:
            active = np.full(n_t, np.nan)
        d_s = np.full(n_t, np.nan if self.d_s is None else self.d_s)
        return MetricRows(r.t, self.tick, index, v, components, np.asarray(d_min, dtype=float), d_s, active)

    def batches(self) -> Iterator[Batch]:
        """The batches in mission order: one for the whole run, or one per WINDOW_S when large."""
        r = self.run
        texts = event_rows([ev for ev in r.events if ev.get("kind") != "ready"])
        coord, metrics, graphs = self.coordination(), self.metrics(), self.graphs()
        t = r.t
        cuts = [0, t.size]
        if self.large:
            edges = np.arange(float(t[0]) + WINDOW_S, float(t[-1]), WINDOW_S)
            cuts = [0, *np.searchsorted(t, edges - 1e-9).tolist(), t.size]
        text_at = np.clip(np.searchsorted(t, [x.t - 1e-9 for x in texts]), 0, t.size - 1).tolist()
        for w, (k0, k1) in enumerate(zip(cuts[:-1], cuts[1:], strict=True)):
            if k1 <= k0:
                continue
            k = slice(k0, k1)
            lo, hi = float(t[k0]), float(t[k1 - 1])
            b = Batch(self.mode == "lockstep", self.extent, self.large, self.d_s, self.layout() if w == 0 else None)
            if self.large:
                b.everyone = self.everyone(k)
                b.summary = self.summary(k1 - 1)
            else:
                for i in range(r.size):
                    if (rows := self.robot(i, k)) is not None:
                        b.robots[i + 1] = rows
            b.coordination = _rows(coord, k)
            b.metrics = _rows(metrics, k)
            b.graphs = [g for g in graphs if lo <= g.t <= hi]
            b.texts = [x for x, at in zip(texts, text_at, strict=True) if k0 <= at < k1]
            yield b


def _rows(rows: Any, k: slice) -> Any:
    """The rows k of a CoordinationRows / MetricRows (every field an array over samples)."""
    return type(rows)(**{f: getattr(rows, f)[k] for f in rows.__dataclass_fields__})


def _open(save: Path | None, spawn: bool, name: str) -> rr.RecordingStream:
    sinks: list[Any] = []
    if save is not None:
        save.parent.mkdir(parents=True, exist_ok=True)
        sinks.append(rr.FileSink(str(save)))
    if spawn:
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise SwarmError("opening the Rerun viewer needs a display (DISPLAY); write a file with --save FILE.rrd")
        rr.spawn(port=VIEWER_PORT, connect=False)
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{VIEWER_PORT}/proxy"))
    if not sinks:
        raise SwarmError("nothing to replay into: give save=FILE.rrd or spawn=True")
    rec = rr.RecordingStream("swarm", recording_id=str(uuid.uuid4()))
    rec.set_sinks(*sinks)
    rec.send_recording_name(name)
    return rec


def write_batches(source: RunBatches, save: Path | None, spawn: bool, name: str) -> ReplaySummary:
    """Every batch of source through a RerunSink into the file and/or a viewer."""
    counting = _Counting(_open(save, spawn, name))
    sink = RerunSink(cast(rr.RecordingStream, counting))
    try:
        for batch in source.batches():
            sink.write(batch)
    finally:
        sink.close()
    r = source.run
    return ReplaySummary(
        dict(counting.rows),
        frozenset(counting.static),
        r.size,
        int(source.present.sum()),
        float(r.t[-1] - r.t[0]),
        save,
    )


def replay(run_dir: Path, *, save: Path | None = None, spawn: bool = True) -> ReplaySummary:
    """Open the run recorded in run_dir (`swarm simulate --out`, `swarm launch --out`) in Rerun
    with the dashboard's blueprint; with `save`, also (spawn=False: only) write it to that .rrd."""
    rec: Recorded = load_recorded(Path(run_dir))
    source = RunBatches(rec.run, rec.scenario, rec.mode, rec.present, rec.filter_active)
    return write_batches(source, save, spawn, f"{rec.scenario.name} ({rec.mode}, {Path(run_dir).name})")


def stream_simulation(
    run: Run, scenario: Scenario, *, save: Path | None = None, spawn: bool = True, mode: str = "discrete"
) -> None:
    """A simulation's run (swarm.sim.simulate) into the dashboard: a viewer, and/or the .rrd `save`."""
    write_batches(RunBatches(run, scenario, mode), save, spawn, f"{scenario.name} ({mode})")
