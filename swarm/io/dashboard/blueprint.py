"""The dashboard's layout, timelines and robot colours (what the viewer shows, not what is logged)."""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun.blueprint as rrb

from swarm.io.dashboard.model import PER_ROBOT_MAX

TIMELINE = "mission_time"
TICKS = "tick"  # lockstep only
TRAIL_S = 30.0  # the visible time range of the trails
SAFETY_ACTIVE_RGB = [255, 191, 0]  # the ring around a robot whose safety filter changed its input
SAFETY_INFEASIBLE_RGB = [255, 0, 64]  # ... and could not meet every barrier
MIN_DISTANCE_RGB = [230, 230, 230]
SAFETY_DISTANCE_RGB = [255, 0, 64]  # the d_s line under the min pair distance
LINK_ROWS_MAX = 16  # the links view draws a row per robot pair up to this many robots (120 pairs)
LINK_HIGH = 0.6  # a pair's line is raised this much above its row while the link exists
_PALETTE = np.array(
    [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
        [188, 189, 34],
        [23, 190, 207],
    ],
    dtype=np.uint8,
)


def colour(agent: int) -> list[int]:
    return [int(c) for c in _PALETTE[(agent - 1) % len(_PALETTE)]]


def link_row(a: int, b: int, n: int) -> float:
    """The row of the links view the pair a < b (1-based, of n robots) is drawn at: 1-2 at the top,
    then 1-3, ..., (n-1)-n at 1."""
    before = (a - 1) * n - (a - 1) * a // 2 + (b - a - 1)  # pairs ahead of (a, b) in (1, 2), (1, 3), ...
    return float(n * (n - 1) // 2 - before)


def blueprint(n_robots: int, safety: bool = False) -> rrb.Blueprint:
    """The layout for n_robots; with `safety` (a [safety] section) also the filter's activity plot.
    Past PER_ROBOT_MAX robots the series are the formation's summary (swarm/io/dashboard/sink.py);
    up to LINK_ROWS_MAX robots, beside the events, the links view (which pair was linked when)."""
    trail = rrb.VisibleTimeRanges(
        rrb.VisibleTimeRange(
            TIMELINE,
            start=rrb.TimeRangeBoundary.cursor_relative(seconds=-TRAIL_S),
            end=rrb.TimeRangeBoundary.cursor_relative(),
        )
    )
    overrides: dict[Any, Any] = {}
    large = n_robots > PER_ROBOT_MAX
    for i in [""] if large else [f"/{i}" for i in range(1, n_robots + 1)]:
        overrides[f"plane/trails/actual{i}"] = trail
        overrides[f"plane/trails/desired{i}"] = trail
    plane = rrb.Spatial2DView(origin="plane", name="Formation (x, y) [m]", overrides=overrides)
    errors = (
        [rrb.TimeSeriesView(origin="errors", name=f"tracking error ||e_i|| of {n_robots} robots: max, median [m]")]
        if large
        else [
            rrb.TimeSeriesView(origin="errors/e_x", name="tracking error e_x [m]"),
            rrb.TimeSeriesView(origin="errors/e_y", name="tracking error e_y [m]"),
        ]
    )
    loop = "loop rate: min, median [Hz]; max neighbour age [ms]" if large else "loop rate [Hz], neighbour age [ms]"
    series = rrb.Vertical(
        *errors,
        rrb.TimeSeriesView(origin="coordination", name="max ||sigma_ij|| [m]"),
        rrb.TimeSeriesView(origin="proximity", name="min pair distance, d_s [m]"),
        *([rrb.TimeSeriesView(origin="safety", name="robots with the safety filter active")] if safety else []),
        rrb.TimeSeriesView(origin="metrics", name="I(t), V(t), components"),
        rrb.TimeSeriesView(origin="loop", name=loop),
    )
    events: Any = rrb.TextLogView(origin="events", name="Events")
    if n_robots <= LINK_ROWS_MAX:
        links = rrb.TimeSeriesView(origin="links", name="links: a row per robot pair, raised while linked")
        events = rrb.Horizontal(events, links, column_shares=[1, 1])
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(plane, series, column_shares=[3, 2]),
            events,
            row_shares=[3, 1],
        ),
        collapse_panels=True,
    )
