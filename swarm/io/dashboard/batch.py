"""What the dashboard's model hands its sink at each take: a Batch of columns (robots' rows, the
formation's coordination, graph frames, the supervisor's metrics, event lines, a large
formation's summary), and the rows' safety-filter codes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from swarm.core.geometry import FloatArray
from swarm.runtime.protocol.messages import AgentState

#: A robot's safety filter at a tick (RobotRows.safety): left its input alone, changed it, or
#: changed it without meeting every barrier (AgentState.safety_active, .safety_feasible).
SAFETY_OFF, SAFETY_ACTIVE, SAFETY_INFEASIBLE = 0, 1, 2

Edges = tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class Layout:
    """A reference arrived: its path, the scene's size, and whether the viewer needs a new layout."""

    size: int
    extent: float
    reference_path: FloatArray  # (K, 2) the virtual centre's path over the mission
    relayout: bool  # first reference, a new formation size or [safety] came/went: blueprint and styles
    safety_distance: float | None = None  # d_s [m] of the scenario's [safety] section, None without one


@dataclass(frozen=True)
class RobotRows:
    """One robot's states since the last take, one row per tick."""

    t: FloatArray
    tick: np.ndarray
    xy: FloatArray  # (K, 2)
    theta: FloatArray
    error: FloatArray  # (K, 2) e_x, e_y; desired position = xy + error
    rate_hz: FloatArray  # NaN where the loop period is unknown
    nbr_age_ms: FloatArray
    safety: np.ndarray  # (K,) SAFETY_OFF, SAFETY_ACTIVE or SAFETY_INFEASIBLE


@dataclass(frozen=True)
class CoordinationRows:
    t: FloatArray
    tick: np.ndarray
    sigma_max: FloatArray
    centre: FloatArray  # (K, 2), NaN before the first reference


@dataclass(frozen=True)
class GraphFrame:
    t: float
    tick: int
    edges: Edges
    segments: FloatArray  # (E, 2, 2) the edges' end positions


@dataclass(frozen=True)
class MetricRows:
    t: FloatArray
    tick: np.ndarray
    I: FloatArray
    V: FloatArray
    components: FloatArray
    min_distance: FloatArray  # the closest pair's distance [m]; NaN where unknown (Metrics: -1)
    safety_distance: FloatArray  # d_s [m] at each row (a constant line); NaN without [safety]
    safety_active: FloatArray  # robots whose filter changed their input; NaN without [safety] and none


@dataclass(frozen=True)
class SummaryRow:
    """A large formation (more than PER_ROBOT_MAX robots) at one take: every live robot's latest
    pose, and the figures over them that stand in for the per-robot series."""

    t: float  # the newest of the robots' latest states
    tick: int
    ids: np.ndarray  # (N,)
    xy: FloatArray  # (N, 2)
    theta: FloatArray  # (N,)
    safety: np.ndarray  # (N,) SAFETY_OFF, SAFETY_ACTIVE or SAFETY_INFEASIBLE
    error_max: float  # max ||e_i|| [m]
    error_median: float
    rate_min_hz: float  # NaN where no loop period is known yet
    rate_median_hz: float
    nbr_age_max_ms: float


@dataclass(frozen=True)
class TextRow:
    t: float
    text: str
    level: str  # "INFO" or "WARN"


@dataclass
class Batch:
    """What to log: everything the model produced since the previous take."""

    lockstep: bool  # also index by tick
    extent: float  # the scene's size [m] (1 before a reference): marker sizes scale with it
    large: bool = False  # more than PER_ROBOT_MAX robots: summarised (summary), not drawn one by one
    safety_distance: float | None = None  # d_s [m] of the current scenario, None without [safety]
    layout: Layout | None = None
    robots: dict[int, RobotRows] = field(default_factory=dict)
    coordination: CoordinationRows | None = None
    graphs: list[GraphFrame] = field(default_factory=list)
    metrics: MetricRows | None = None
    texts: list[TextRow] = field(default_factory=list)
    summary: SummaryRow | None = None
    everyone: RobotRows | None = None  # a large formation: every robot's rows together, not in robots

    @property
    def empty(self) -> bool:
        return not (
            self.layout
            or self.robots
            or self.everyone
            or self.coordination
            or self.graphs
            or self.metrics
            or self.texts
        )


def robot_rows(a: FloatArray) -> RobotRows:
    """RobotRows of the model's rows (t, tick, x, y, theta, e_x, e_y, rate, nbr age, safety)."""
    return RobotRows(
        a[:, 0], a[:, 1].astype(np.int64), a[:, 2:4], a[:, 4], a[:, 5:7], a[:, 7], a[:, 8], a[:, 9].astype(np.int8)
    )


def summary_row(states: Mapping[int, AgentState]) -> SummaryRow:
    """The SummaryRow of these robots' states (at least one)."""
    ids = np.array(sorted(states), dtype=np.int64)
    rows = [states[int(i)] for i in ids]
    a = np.array([(s.t, s.x, s.y, s.theta, s.e_x, s.e_y, s.loop_period_s, s.nbr_age_max_s) for s in rows], dtype=float)
    newest = int(np.argmax(a[:, 0]))
    norms = np.hypot(a[:, 4], a[:, 5])
    known = a[:, 6] > 0
    rates = 1.0 / a[known, 6]
    return SummaryRow(
        t=float(a[newest, 0]),
        tick=rows[newest].tick,
        ids=ids,
        xy=a[:, 1:3],
        theta=a[:, 3],
        safety=np.array([safety_code(s) for s in rows], dtype=np.int8),
        error_max=float(norms.max()),
        error_median=float(np.median(norms)),
        rate_min_hz=float(rates.min()) if known.any() else math.nan,
        rate_median_hz=float(np.median(rates)) if known.any() else math.nan,
        nbr_age_max_ms=float(1e3 * a[:, 7].max()),
    )


def safety_code(s: AgentState) -> int:
    if not s.safety_feasible:
        return SAFETY_INFEASIBLE
    return SAFETY_ACTIVE if s.safety_active else SAFETY_OFF
