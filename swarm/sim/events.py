"""Range-graph switches located as integration events (continuous mode).

A range graph (swarm.core.graph.in_range) adds the edge (i, j) when the pair distance d_ij falls
below R = radius_m and removes it when d_ij exceeds R + h, h = hysteresis_m. Along the continuous
closed loop (4.1) the graph is piecewise constant; for the graph in force each pair has a guard

    g_ij = d_ij - R          absent edge: it is added where g_ij falls through 0,
    g_ij = R + h - d_ij      present edge: it is removed where g_ij falls through 0,

solve_ivp locates the first zero on the dense output (brentq, to ~1e-15 s), the integration stops
there, the edge toggles and the integration restarts. The result then no longer depends on the
output grid, as it did when the graph was re-evaluated at output ticks only (an error first order
in dt). With h = 0 a pair can chatter at R (sliding, infinitely many switches): that is refused.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from swarm.core.geometry import FloatArray
from swarm.core.graph import BoolArray, edge_events
from swarm.scenario import RangeGraph

RTOL = 1e-12
ATOL = 1e-13

Rhs = Callable[[float, FloatArray, BoolArray], FloatArray]
Sample = tuple[float, FloatArray, BoolArray]
Guard = Callable[..., float]


def _guard(a: int, b: int, level: float, sign: float) -> Guard:
    def g(t: float, x: FloatArray, *_: object) -> float:  # solve_ivp passes rhs's args on
        return sign * (math.hypot(x[a] - x[b], x[a + 1] - x[b + 1]) - level)

    g.terminal = True  # type: ignore[attr-defined]
    g.direction = -1.0  # type: ignore[attr-defined]
    return g


def guards(adjacency: BoolArray, graph: RangeGraph, width: int = 3) -> tuple[list[Guard], list[tuple[int, int]]]:
    """One guard per pair i < j for the graph in force (states x = (x_1, y_1, theta_1, ...), `width`
    values per robot)."""
    n = adjacency.shape[0]
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    kept, absent = (graph.radius_m + graph.hysteresis_m, -1.0), (graph.radius_m, 1.0)
    return [_guard(width * i, width * j, *(kept if adjacency[i, j] else absent)) for i, j in pairs], pairs


def integrate(
    rhs: Rhs,
    span: tuple[float, float],
    x: FloatArray,
    adjacency: BoolArray,
    graph: RangeGraph | None,
    grid: NDArray[np.floating[Any]],
    events: list[dict[str, object]],
    width: int = 3,
) -> tuple[list[Sample], FloatArray, BoolArray]:
    """Integrate x' = rhs(t, x, adjacency) over span, toggling range edges where they switch
    (`width` state values per robot, the position first).

    Returns the samples (t, x, adjacency in force) at the times of `grid` inside span and at its
    end, the state at the end and the graph in force there; switches are appended to `events`.
    """
    ta, tb = span
    samples: list[Sample] = []
    while True:
        g, pairs = guards(adjacency, graph, width) if graph is not None else ([], [])
        t_eval = [*grid[(grid > ta) & (grid < tb - 1e-12)], tb]
        sol = solve_ivp(
            rhs, (ta, tb), x, method="DOP853", t_eval=t_eval, rtol=RTOL, atol=ATOL, args=(adjacency,), events=g or None
        )
        if not sol.success:
            raise RuntimeError(f"continuous integration failed on [{ta}, {tb}]: {sol.message}")
        if len(sol.t):  # no grid point may lie before the switch
            samples.extend((float(t), y, adjacency) for t, y in zip(sol.t, sol.y.T, strict=True))
        if sol.status != 1:  # reached tb
            return samples, sol.y[:, -1].copy(), adjacency
        hit = [k for k, te in enumerate(sol.t_events) if te.size]
        t_e = float(min(sol.t_events[k][0] for k in hit))
        toggled = [k for k in hit if sol.t_events[k][0] == t_e]
        x = sol.y_events[toggled[0]][0].copy()
        new = adjacency.copy()
        for k in toggled:
            i, j = pairs[k]
            new[i, j] = new[j, i] = not adjacency[i, j]
        _refuse_chattering(rhs, t_e, x, new, [pairs[k] for k in toggled], graph, width)  # type: ignore[arg-type]
        events.extend(edge_events(t_e, adjacency, new))
        adjacency, ta = new, t_e


def _refuse_chattering(
    rhs: Rhs,
    t: float,
    x: FloatArray,
    adjacency: BoolArray,
    toggled: list[tuple[int, int]],
    graph: RangeGraph,
    width: int = 3,
) -> None:
    """A toggled edge whose new guard starts at 0 and falls (possible with h = 0 only) would switch
    back at once, and again: a sliding mode that no sequence of switches resolves."""
    w = width
    for i, j in toggled:
        dx = x[w * i : w * i + 2] - x[w * j : w * j + 2]
        d = math.hypot(*dx)
        margin = graph.radius_m + graph.hysteresis_m - d if adjacency[i, j] else d - graph.radius_m
        if margin > 1e-12:
            continue
        rate = rhs(t, x, adjacency)
        d_rate = float(np.dot(dx, rate[w * i : w * i + 2] - rate[w * j : w * j + 2])) / d
        if (-d_rate if adjacency[i, j] else d_rate) < 0:
            raise RuntimeError(
                f"the range graph chatters: edge ({i + 1}, {j + 1}) would switch back at once at t = {t:.9g} s "
                f"(distance {d:.9g} m); continuous mode needs hysteresis_m > 0"
            )
