"""Writes the formation model's batches to a Rerun recording stream.

Per-robot samples go out as columns (a few send_columns per robot and batch, not several log
calls per tick); styles are logged once, static. Paths are trails: one point per robot and tick,
drawn over the blueprint's visible time range (nothing is re-logged).

Entities
  plane/robots/<i>            heading arrow of robot i (latest)
  plane/trails/actual/<i>     robot i's position each tick (drawn with a 30 s visible range)
  plane/trails/desired/<i>    robot i's desired position each tick (same range)
  plane/centre                the virtual centre; plane/reference (static) its path
  plane/graph                 the current communication graph (mutual edges)
  plane/safety/<i>            a ring round robot i while its safety filter changes its input
                              (amber; red when infeasible), radius d_s / 2 (two rings touch at d_s),
                              at least 1.5 % of the scene
  errors/e_x/<i>, errors/e_y/<i>   tracking error components
  coordination/sigma_max      largest ||sigma_ij|| over all pairs
  metrics/I, metrics/V, metrics/components   from the supervisor
  metrics/edges               how many links (mutual edges) the graph has, at each graph frame
  links/<a>-<b>               the link between robots a < b as a step line: at its row of the links
                              view (link_row), raised by LINK_HIGH while the link exists (formations
                              of up to LINK_ROWS_MAX robots)
  proximity/min_distance      the closest pair's distance (supervisor); proximity/safety_distance d_s
  safety/active               how many robots' safety filters changed their input (with [safety])
  loop/rate_hz/<i>, loop/nbr_age_ms/<i>      loop statistics
  events                      perturbations, edges, joins/leaves, reference changes, drops

A large formation (more than PER_ROBOT_MAX robots, swarm/io/dashboard/model.py) is summarised
instead: a few entities for all robots, so a batch costs a few calls however many robots there are.
  plane/robots                every live robot's heading arrow (latest), at each batch
  plane/trails/actual, plane/trails/desired   the states drawn, one row per mission time
  plane/safety                rings round the robots whose filter acts (latest), at each batch
  errors/norm/max, errors/norm/median        max and median ||e_i|| over the live robots
  loop/rate_hz/min, loop/rate_hz/median, loop/nbr_age_ms/max
"""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr

from swarm.core.geometry import FloatArray
from swarm.io.dashboard.batch import (
    SAFETY_INFEASIBLE,
    SAFETY_OFF,
    Batch,
    CoordinationRows,
    GraphFrame,
    Layout,
    MetricRows,
    RobotRows,
    SummaryRow,
)
from swarm.io.dashboard.blueprint import (
    _PALETTE,
    LINK_HIGH,
    LINK_ROWS_MAX,
    MIN_DISTANCE_RGB,
    SAFETY_ACTIVE_RGB,
    SAFETY_DISTANCE_RGB,
    SAFETY_INFEASIBLE_RGB,
    TICKS,
    TIMELINE,
    blueprint,
    colour,
    link_row,
)
from swarm.io.dashboard.model import PER_ROBOT_MAX

#: The large formation's summary series: entity, legend.
SUMMARY_SERIES = (
    ("errors/norm/max", "max ||e_i||"),
    ("errors/norm/median", "median ||e_i||"),
    ("loop/rate_hz/min", "min loop rate"),
    ("loop/rate_hz/median", "median loop rate"),
    ("loop/nbr_age_ms/max", "max neighbour age"),
)


def link_columns(
    frames: list[GraphFrame], linked_before: set[tuple[int, int]], n: int
) -> list[tuple[tuple[int, int], FloatArray]]:
    """The links view's values at these graph frames, for the pairs linked in one of them or at the
    frame logged before (so that a link's end is drawn): the pair's row (link_row), plus LINK_HIGH
    where it is linked. None past LINK_ROWS_MAX robots."""
    if not 2 <= n <= LINK_ROWS_MAX:
        return []
    linked = [set(g.edges) for g in frames]
    return [
        ((a, b), link_row(a, b, n) + LINK_HIGH * np.array([(a, b) in s for s in linked], dtype=float))
        for a, b in sorted(linked_before.union(*linked))
    ]


class RerunSink:
    def __init__(self, rec: rr.RecordingStream) -> None:
        self.rec = rec
        self._styled: set[int | str | tuple[int, int]] = set()
        self._ringed: set[int] = set()  # robots whose last logged safety row drew a ring
        self._size = 0  # robots in the formation (from the last layout)
        self._linked: set[tuple[int, int]] = set()  # the links of the last graph frame logged

    # ---- time ----

    def _index(self, t: np.ndarray, tick: np.ndarray, lockstep: bool) -> list[Any]:
        idx = [rr.TimeColumn(TIMELINE, duration=t)]
        if lockstep:
            idx.append(rr.TimeColumn(TICKS, sequence=tick))
        return idx

    def _at(self, t: float, tick: int | None, lockstep: bool) -> None:
        self.rec.reset_time()
        self.rec.set_time(TIMELINE, duration=t)
        if lockstep and tick is not None:
            self.rec.set_time(TICKS, sequence=tick)

    # ---- a batch ----

    def write(self, b: Batch) -> None:
        if b.layout is not None:
            self._layout(b.layout)
        if b.large:
            self._trails(b)
            if b.summary is not None:
                self._summary(b.summary, b)
        else:
            for i, rows in b.robots.items():
                self._robot(i, rows, b.extent, b.lockstep)
                self._safety(i, rows, b, b.lockstep)
        if b.coordination is not None:
            self._coordination(b.coordination, b.extent, b.lockstep)
        for g in b.graphs:
            self._at(g.t, g.tick, b.lockstep)
            strips = g.segments.astype(np.float32)  # (E, 2, 2), one strip per edge: Rerun's numpy path
            self.rec.log("plane/graph", rr.LineStrips2D(strips, colors=[[200, 200, 200]], radii=[0.0015 * b.extent]))
        self._links(b.graphs, b.lockstep)
        if b.metrics is not None:
            self._metrics(b.metrics, b.lockstep)
        for row in b.texts:
            self._at(row.t, None, b.lockstep)
            self.rec.log("events", rr.TextLog(row.text, level=row.level))

    def _layout(self, lay: Layout) -> None:
        rec = self.rec
        self._size = lay.size
        if lay.relayout:
            rec.send_blueprint(blueprint(lay.size, safety=lay.safety_distance is not None))
            rec.log("metrics/edges", rr.SeriesLines(names=["links"]), static=True)
            if lay.size > PER_ROBOT_MAX:
                for k, (entity, name) in enumerate(SUMMARY_SERIES):
                    rec.log(entity, rr.SeriesLines(colors=[colour(1 + k % 2)], names=[name]), static=True)
            for i in range(1, lay.size + 1 if lay.size <= PER_ROBOT_MAX else 1):
                style = rr.SeriesLines(colors=[colour(i)], names=[f"robot {i}"])
                rec.log(f"errors/e_x/{i}", style, static=True)
                rec.log(f"errors/e_y/{i}", style, static=True)
            rec.log(
                "proximity/min_distance",
                rr.SeriesLines(colors=[MIN_DISTANCE_RGB], names=["min pair distance"]),
                static=True,
            )
            rec.log(
                "proximity/safety_distance",
                rr.SeriesLines(colors=[SAFETY_DISTANCE_RGB], names=["d_s (safety distance)"], widths=[1.0]),
                static=True,
            )
            rec.log(
                "safety/active",
                rr.SeriesLines(colors=[SAFETY_ACTIVE_RGB], names=["filter active"], interpolation_mode="StepAfter"),
                static=True,
            )
        rec.log(
            "plane/reference",
            rr.LineStrips2D([lay.reference_path], colors=[[110, 110, 110]], radii=[0.001 * lay.extent]),
            static=True,
        )

    def _robot(self, i: int, r: RobotRows, extent: float, lockstep: bool) -> None:
        rec = self.rec
        idx = self._index(r.t, r.tick, lockstep)
        heading = np.column_stack((np.cos(r.theta), np.sin(r.theta))) * (0.04 * extent)
        rec.send_columns(f"plane/robots/{i}", indexes=idx, columns=rr.Arrows2D.columns(origins=r.xy, vectors=heading))
        rec.send_columns(f"plane/trails/actual/{i}", indexes=idx, columns=rr.Points2D.columns(positions=r.xy))
        rec.send_columns(
            f"plane/trails/desired/{i}", indexes=idx, columns=rr.Points2D.columns(positions=r.xy + r.error)
        )
        rec.send_columns(f"errors/e_x/{i}", indexes=idx, columns=rr.Scalars.columns(scalars=r.error[:, 0]))
        rec.send_columns(f"errors/e_y/{i}", indexes=idx, columns=rr.Scalars.columns(scalars=r.error[:, 1]))
        ok = ~np.isnan(r.rate_hz)
        if ok.any():
            rec.send_columns(
                f"loop/rate_hz/{i}",
                indexes=self._index(r.t[ok], r.tick[ok], lockstep),
                columns=rr.Scalars.columns(scalars=r.rate_hz[ok]),
            )
        ok = ~np.isnan(r.nbr_age_ms)  # (unknown in a replayed run)
        if ok.any():
            rec.send_columns(
                f"loop/nbr_age_ms/{i}",
                indexes=self._index(r.t[ok], r.tick[ok], lockstep),
                columns=rr.Scalars.columns(scalars=r.nbr_age_ms[ok]),
            )
        if i not in self._styled:
            self._styled.add(i)
            col, radius = colour(i), 0.003 * extent
            rec.log(f"plane/robots/{i}", rr.Arrows2D.from_fields(colors=[col], labels=[str(i)]), static=True)
            rec.log(f"plane/trails/actual/{i}", rr.Points2D.from_fields(colors=[col], radii=[radius]), static=True)
            rec.log(
                f"plane/trails/desired/{i}",
                rr.Points2D.from_fields(colors=[[*col, 90]], radii=[0.7 * radius]),
                static=True,
            )

    def _trails(self, b: Batch) -> None:
        """A large formation's trails: every state drawn in this batch, one row per mission time."""
        r = b.everyone
        if r is None:
            return
        order = np.argsort(r.t, kind="stable")
        t, tick, xy = r.t[order], r.tick[order], r.xy[order]
        desired = xy + r.error[order]
        times, first, counts = np.unique(t, return_index=True, return_counts=True)
        idx = self._index(times, tick[first], b.lockstep)
        for entity, points in (("plane/trails/actual", xy), ("plane/trails/desired", desired)):
            cols = rr.Points2D.columns(positions=points).partition(counts)
            self.rec.send_columns(entity, indexes=idx, columns=cols)
        if "trails" not in self._styled:
            self._styled.add("trails")
            radius = 0.002 * b.extent
            self.rec.log("plane/trails/actual", rr.Points2D.from_fields(radii=[radius]), static=True)
            self.rec.log(
                "plane/trails/desired",
                rr.Points2D.from_fields(colors=[[200, 200, 200, 90]], radii=[0.7 * radius]),
                static=True,
            )

    def _summary(self, s: SummaryRow, b: Batch) -> None:
        """A large formation at this batch: every robot's heading, the rings, the summary series."""
        rec = self.rec
        self._at(s.t, s.tick, b.lockstep)
        colours = _PALETTE[(s.ids - 1) % len(_PALETTE)]
        heading = np.column_stack((np.cos(s.theta), np.sin(s.theta))) * (0.01 * b.extent)
        rec.log("plane/robots", rr.Arrows2D(origins=s.xy, vectors=heading, colors=colours))
        on = s.safety != SAFETY_OFF
        if on.any() or "rings" in self._styled:  # an empty row clears the rings of the last batch
            self._styled.add("rings")
            bad = s.safety[on] == SAFETY_INFEASIBLE
            radius = max(0.5 * (b.safety_distance or 0.0), 0.015 * b.extent)
            rec.log(
                "plane/safety",
                rr.Ellipses2D(
                    centers=s.xy[on],
                    half_sizes=np.full((int(on.sum()), 2), radius),
                    colors=np.where(bad[:, None], SAFETY_INFEASIBLE_RGB, SAFETY_ACTIVE_RGB).astype(np.uint8),
                ),
            )
        values = (s.error_max, s.error_median, s.rate_min_hz, s.rate_median_hz, s.nbr_age_max_ms)
        for (entity, _), value in zip(SUMMARY_SERIES, values, strict=True):
            if value == value:  # not NaN (no loop period known yet)
                rec.log(entity, rr.Scalars(value))

    def _safety(self, i: int, r: RobotRows, b: Batch, lockstep: bool) -> None:
        """plane/safety/<i>: a ring at each tick the filter acted, an empty row where it stopped acting."""
        on = r.safety != SAFETY_OFF
        before = np.concatenate(([i in self._ringed], on[:-1]))
        rows = on | before  # rows that draw a ring, and the first row of each stretch without one
        if not rows.any():
            return
        if on[-1]:
            self._ringed.add(i)
        else:
            self._ringed.discard(i)
        d_s = b.safety_distance
        radius = max(0.5 * d_s if d_s else 0.0, 0.015 * b.extent)
        bad = r.safety[on] == SAFETY_INFEASIBLE
        n = int(on.sum())
        colours = np.where(bad[:, None], SAFETY_INFEASIBLE_RGB, SAFETY_ACTIVE_RGB).astype(np.uint8).reshape(n, 3)
        line = np.where(bad, 0.004, 0.002) * b.extent
        cols = rr.Ellipses2D.columns(
            centers=r.xy[on].reshape(n, 2),
            half_sizes=np.full((n, 2), radius),
            colors=colours,
            line_radii=line,
        ).partition(on[rows].astype(np.int64))
        self.rec.send_columns(f"plane/safety/{i}", indexes=self._index(r.t[rows], r.tick[rows], lockstep), columns=cols)

    def _coordination(self, c: CoordinationRows, extent: float, lockstep: bool) -> None:
        rec = self.rec
        idx = self._index(c.t, c.tick, lockstep)
        rec.send_columns("coordination/sigma_max", indexes=idx, columns=rr.Scalars.columns(scalars=c.sigma_max))
        rec.send_columns("plane/centre", indexes=idx, columns=rr.Points2D.columns(positions=c.centre))
        if "centre" not in self._styled:
            self._styled.add("centre")
            rec.log(
                "plane/centre",
                rr.Points2D.from_fields(colors=[[255, 255, 255]], radii=[0.006 * extent], labels=["virtual centre"]),
                static=True,
            )

    def _metrics(self, m: MetricRows, lockstep: bool) -> None:
        for entity, values in (
            ("metrics/I", m.I),
            ("metrics/V", m.V),  # (NaN: a replayed run whose V the results cannot form)
            ("metrics/components", m.components),
            ("proximity/min_distance", m.min_distance),
            ("proximity/safety_distance", m.safety_distance),
            ("safety/active", m.safety_active),
        ):
            ok = ~np.isnan(values)  # unknown (Metrics: -1), or no [safety] section
            if ok.any():
                self.rec.send_columns(
                    entity,
                    indexes=self._index(m.t[ok], m.tick[ok], lockstep),
                    columns=rr.Scalars.columns(scalars=values[ok]),
                )

    def _links(self, frames: list[GraphFrame], lockstep: bool) -> None:
        """metrics/edges at each graph frame; links/<a>-<b> (link_columns)."""
        if not frames:
            return
        t = np.array([g.t for g in frames], dtype=float)
        idx = self._index(t, np.array([g.tick for g in frames], dtype=np.int64), lockstep)
        counts = np.array([len(g.edges) for g in frames], dtype=float)
        self.rec.send_columns("metrics/edges", indexes=idx, columns=rr.Scalars.columns(scalars=counts))
        for (a, b), values in link_columns(frames, self._linked, self._size):
            if (a, b) not in self._styled:
                self._styled.add((a, b))
                style = rr.SeriesLines(colors=[colour(a)], names=[f"{a}-{b}"], interpolation_mode="StepAfter")
                self.rec.log(f"links/{a}-{b}", style, static=True)
            self.rec.send_columns(f"links/{a}-{b}", indexes=idx, columns=rr.Scalars.columns(scalars=values))
        self._linked = set(frames[-1].edges)

    # ---- lifetime ----

    def flush(self) -> None:
        self.rec.flush()

    def close(self) -> None:
        """Flush and disconnect: a file sink gets its footer (a valid .rrd after SIGTERM too)."""
        self.rec.flush()
        self.rec.disconnect()
