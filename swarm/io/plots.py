"""Thesis-style figures of a recorded run (paths per phase, errors, sigma, I, V, edges, links), in
FIGURE_FORMATS at any dpi (save_figure)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from swarm.core.geometry import FloatArray
from swarm.io.figures import KINDS, figure
from swarm.io.links import link_history

FIGURE_FORMATS = ("png", "svg", "pdf")
#: The figures drawn from a series, by kind (the others are drawn from q, p_d, e).
SERIES_OF = {"index_I": "I", "lyapunov_V": "V", "edges": "edges"}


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
    """Write the figures of swarm.io.figures (KINDS) into out_dir as fmt (png, svg, pdf) at dpi;
    return their paths. q (T, N, 3), p_d (T, N, 2), e (T, N, 2); series holds I, V, edges (T,)
    (a series it lacks has no figure)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for kind in KINDS:
        if SERIES_OF.get(kind, "") not in ("", *series):
            continue
        written.append(save_figure(figure(kind, t, q, p_d, e, series, phase_starts), out_dir / kind, fmt, dpi))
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
