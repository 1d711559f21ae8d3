"""Thesis-style figures of a recorded run (paths per phase, errors, sigma, I, V, edges, links), in
FIGURE_FORMATS at any dpi (save_figure)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from swarm.core.geometry import FloatArray
from swarm.io.links import link_history

FIGURE_FORMATS = ("png", "svg", "pdf")


def save_figure(fig: Any, path_without_suffix: Path, fmt: str = "png", dpi: int = 110) -> Path:
    """Write fig as path_without_suffix.<fmt> (png, svg or pdf) at dpi, close it, return the path."""
    if fmt not in FIGURE_FORMATS:
        raise ValueError(f"figure format {fmt!r} is not one of {', '.join(FIGURE_FORMATS)}")
    if dpi <= 0:
        raise ValueError(f"figure dpi must be positive, got {dpi}")
    path = path_without_suffix.with_name(f"{path_without_suffix.name}.{fmt}")
    fig.tight_layout()
    fig.savefig(path, dpi=dpi, format=fmt)
    plt.close(fig)
    return path


def _save(fig: Any, path: Path) -> Path:
    """save_figure for a path that carries its suffix (paths-x.png)."""
    return save_figure(fig, path.with_suffix(""), path.suffix.lstrip(".") or "png")


def plot_run(
    out_dir: Path,
    t: FloatArray,
    q: FloatArray,
    p_d: FloatArray,
    e: FloatArray,
    series: dict[str, FloatArray],
    phase_starts: list[float],
    *,
    fmt: str = "png",
    dpi: int = 110,
) -> list[Path]:
    """Write the figures into out_dir as fmt (png, svg, pdf) at dpi; return their paths.

    q (T, N, 3), p_d (T, N, 2), e (T, N, 2); series holds I, V, edges (T,).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    n = q.shape[1]
    colours = plt.cm.tab10(np.arange(n) % 10)
    written = []
    bounds = [*phase_starts, float(t[-1])]
    phases = [(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a] or [(0.0, float(t[-1]))]
    fig, axes = plt.subplots(1, len(phases) + 1, figsize=(4.2 * (len(phases) + 1), 4.2), squeeze=False)
    for ax, (a, b) in zip(axes[0], [*phases, (float(t[0]), float(t[-1]))], strict=True):
        m = (t >= a) & (t <= b)
        for i in range(n):
            ax.plot(p_d[m, i, 0], p_d[m, i, 1], "-", color=colours[i], lw=1.2)
            ax.plot(q[m, i, 0], q[m, i, 1], "--", color=colours[i], lw=1.0, label=f"robot {i + 1}")
        ax.set_title(f"t = {a:g} .. {b:g} s")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
    axes[0][-1].legend(fontsize=7, loc="best")
    fig.suptitle("desired (solid) and actual (dashed) paths")
    written.append(save_figure(fig, out_dir / "paths", fmt, dpi))

    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for k, name in enumerate(("x", "y")):
        for i in range(n):
            axes[k].plot(t, e[:, i, k], color=colours[i], lw=1, label=f"e_{i + 1}")
        axes[k].set_ylabel(f"tracking error {name} [m]")
    axes[1].set_xlabel("t [s]")
    axes[0].legend(fontsize=7, ncol=min(n, 6))
    written.append(save_figure(fig, out_dir / "tracking_errors", fmt, dpi))

    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)][:15]
    for k, name in enumerate(("x", "y")):
        for i, j in pairs:
            axes[k].plot(t, e[:, i, k] - e[:, j, k], lw=1, label=f"sigma_{i + 1}{j + 1}")
        axes[k].set_ylabel(f"coordination error {name} [m]")
    axes[1].set_xlabel("t [s]")
    axes[0].legend(fontsize=7, ncol=5)
    written.append(save_figure(fig, out_dir / "coordination_errors", fmt, dpi))

    for key, label, fname, log in (
        ("I", "formation index I(t) (3.54)", "index_I", True),
        ("V", "Lyapunov function V(t)", "lyapunov_V", True),
        ("edges", "edges in the communication graph", "edges", False),
    ):
        if key not in series:
            continue
        fig, ax = plt.subplots(figsize=(8, 3))
        y = series[key]
        ax.plot(t, y, lw=1.2)
        if log and np.all(y >= 0) and np.any(y > 0):
            ax.set_yscale("symlog", linthresh=max(float(np.max(y)) * 1e-6, 1e-12))
        ax.set_xlabel("t [s]")
        ax.set_ylabel(label)
        written.append(save_figure(fig, out_dir / fname, fmt, dpi))
    return written


LINKS_SHOWN_MAX = 120  # pairs drawn in the links timeline (those linked longest first past it)


def plot_links(out_dir: Path, t: FloatArray, adjacency: Any, *, fmt: str = "png", dpi: int = 110) -> list[Path]:
    """links.<fmt>: which links of the graph existed when, from the run's adjacency (T, N, N) at
    times t (T,) (swarm.io.links.link_history): a row per robot pair that was ever linked, a bar
    over each span of its link. [] (no figure) if no pair was ever linked, else [its path]."""
    history = link_history(t, adjacency)
    spans = history.spans()
    if not spans:
        return []
    length: dict[tuple[int, int], float] = {}
    for s in spans:
        length[(s.a, s.b)] = length.get((s.a, s.b), 0.0) + s.end_s - s.start_s
    pairs = sorted(length)
    if len(pairs) > LINKS_SHOWN_MAX:
        pairs = sorted(sorted(pairs, key=lambda p: -length[p])[:LINKS_SHOWN_MAX])
    row = {p: len(pairs) - k for k, p in enumerate(pairs)}  # 1-2 at the top
    t0, t1 = float(history.change_s[0]), history.end_s
    fig, ax = plt.subplots(figsize=(8, min(12.0, 1.2 + 0.22 * len(pairs))))
    for s in spans:
        if (s.a, s.b) in row:
            width = max(s.end_s - s.start_s, 1e-3 * max(t1 - t0, 1e-9))  # a link of one sample stays visible
            ax.broken_barh([(s.start_s, width)], (row[(s.a, s.b)] - 0.4, 0.8), color="tab:blue")
    ax.set_yticks([row[p] for p in pairs], [f"{a}-{b}" for a, b in pairs], fontsize=7 if len(pairs) > 30 else 9)
    ax.set_ylim(0.4, len(pairs) + 0.6)
    ax.set_xlim(t0, t1 if t1 > t0 else t0 + 1.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("robot pair")
    shown = "" if len(pairs) == len(length) else f" ({len(pairs)} of {len(length)} pairs: the longest linked)"
    changes = len(history.graphs) - 1
    ax.set_title(f"links of the communication graph: {changes} change{'s' * (changes != 1)}{shown}")
    ax.grid(axis="x", alpha=0.3)
    return [save_figure(fig, out_dir / "links", fmt, dpi)]
