"""A run's thesis-style figures as matplotlib Figure objects: what `Run.plot` returns
(swarm/api/run.py) and what swarm/io/plots.py's plot_run saves (`swarm simulate --plot`).

Figures are made with matplotlib.figure.Figure, not pyplot: no backend is chosen or changed (a
notebook keeps its own), and nothing is kept by pyplot once the caller drops them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

from swarm.core.geometry import FloatArray

#: The figures, by the name plot_run gives their files.
KINDS = ("paths", "tracking_errors", "coordination_errors", "index_I", "lyapunov_V", "edges")
#: Pairs drawn in the coordination-error figure (as plot_run).
MAX_PAIRS = 15


def _colours(n: int) -> Any:
    from matplotlib import colormaps

    return colormaps["tab10"](np.arange(n) % 10)


def paths(t: FloatArray, q: FloatArray, p_d: FloatArray, phase_starts: list[float]) -> Figure:
    """Desired (solid) and actual (dashed) paths, one panel per phase and one of the whole run."""
    n = q.shape[1]
    colours = _colours(n)
    bounds = [*phase_starts, float(t[-1])]
    phases = [(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a] or [(0.0, float(t[-1]))]
    fig = Figure(figsize=(4.2 * (len(phases) + 1), 4.2), layout="tight")
    axes = fig.subplots(1, len(phases) + 1, squeeze=False)[0]
    for ax, (a, b) in zip(axes, [*phases, (float(t[0]), float(t[-1]))], strict=True):
        m = (t >= a) & (t <= b)
        for i in range(n):
            ax.plot(p_d[m, i, 0], p_d[m, i, 1], "-", color=colours[i], lw=1.2)
            ax.plot(q[m, i, 0], q[m, i, 1], "--", color=colours[i], lw=1.0, label=f"robot {i + 1}")
        ax.set_title(f"t = {a:g} .. {b:g} s")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
    axes[-1].legend(fontsize=7, loc="best")
    fig.suptitle("desired (solid) and actual (dashed) paths")
    return fig


def errors(t: FloatArray, e: FloatArray, *, coordination: bool) -> Figure:
    """Tracking errors e_i (x and y), or the coordination errors sigma_ij = e_i - e_j of the first pairs."""
    n = e.shape[1]
    colours = _colours(n)
    fig = Figure(figsize=(8, 5), layout="tight")
    axes = fig.subplots(2, 1, sharex=True)
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)][:MAX_PAIRS]
    for k, name in enumerate(("x", "y")):
        if coordination:
            for i, j in pairs:
                axes[k].plot(t, e[:, i, k] - e[:, j, k], lw=1, label=f"sigma_{i + 1}{j + 1}")
            axes[k].set_ylabel(f"coordination error {name} [m]")
        else:
            for i in range(n):
                axes[k].plot(t, e[:, i, k], color=colours[i], lw=1, label=f"e_{i + 1}")
            axes[k].set_ylabel(f"tracking error {name} [m]")
    axes[1].set_xlabel("t [s]")
    axes[0].legend(fontsize=7, ncol=5 if coordination else min(n, 6))
    return fig


def series(t: FloatArray, y: FloatArray, label: str, *, log: bool) -> Figure:
    """One time series (I, V or the edge count), symlog when `log` and it is non-negative."""
    fig = Figure(figsize=(8, 3), layout="tight")
    ax = fig.subplots()
    ax.plot(t, y, lw=1.2)
    if log and np.all(y >= 0) and np.any(y > 0):
        ax.set_yscale("symlog", linthresh=max(float(np.max(y)) * 1e-6, 1e-12))
    ax.set_xlabel("t [s]")
    ax.set_ylabel(label)
    return fig


def figure(
    kind: str,
    t: FloatArray,
    q: FloatArray,
    p_d: FloatArray,
    e: FloatArray,
    metrics: dict[str, Any],
    phase_starts: list[float],
) -> Figure:
    """The figure `kind` (one of KINDS); `metrics` holds the series I, V, edges (T,)."""
    if kind == "paths":
        return paths(t, q, p_d, phase_starts)
    if kind in ("tracking_errors", "coordination_errors"):
        return errors(t, e, coordination=kind == "coordination_errors")
    if kind == "index_I":
        return series(t, metrics["I"], "formation index I(t) (3.54)", log=True)
    if kind == "lyapunov_V":
        return series(t, metrics["V"], f"Lyapunov function V(t) {metrics.get('V_function', '')}".strip(), log=True)
    if kind == "edges":
        return series(t, np.asarray(metrics["edges"], dtype=float), "edges in the communication graph", log=False)
    raise ValueError(f"no figure {kind!r}; figures: {', '.join(KINDS)}")
