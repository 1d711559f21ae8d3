"""`swarm compare`'s figures, in swarm.io.plots' style (desired solid, actual dashed, one colour
per robot; I on a symlog axis).

- paths-<law>.png: one row per gain variant, one column per time window and the whole run;
- index_I.png:     I(t) of every law at nominal gains (as Figures 6.22, 6.36), then one panel per
                   law with its variants;
- errors.png:      per law, RMS over robots of ||e_i(t)|| and max_ij ||sigma_ij(t)||, per variant;
- summary.png:     bars of RMS ||e||, RMS max ||sigma|| and the control effort, per law and variant.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from swarm.core.geometry import FloatArray
from swarm.io.compare import NOMINAL, Measured
from swarm.io.plots import save_figure

STYLES = ("-", "--", ":", "-.")


def _symlog(ax: Any, y: FloatArray) -> None:
    if np.all(y >= 0) and np.any(y > 0):
        ax.set_yscale("symlog", linthresh=max(float(np.max(y)) * 1e-6, 1e-12))


def _by_entry(measured: list[Measured]) -> dict[str, list[Measured]]:
    out: dict[str, list[Measured]] = {}
    for m in measured:
        out.setdefault(m.entry, []).append(m)
    return out


def _paths(out: Path, entry: str, runs: list[Measured], spans: list[tuple[float, float]], fmt: str, dpi: int) -> Path:
    cols = [*spans, (0.0, float(runs[0].t[-1]))] if len(spans) > 1 else spans
    n = runs[0].q.shape[1]
    colours = plt.cm.tab10(np.arange(n) % 10)
    fig, axes = plt.subplots(len(runs), len(cols), figsize=(4.2 * len(cols), 4.0 * len(runs)), squeeze=False)
    for row, m in zip(axes, runs, strict=True):
        for ax, (a, b) in zip(row, cols, strict=True):
            k = (m.t >= a) & (m.t <= b)
            for i in range(n):
                ax.plot(m.p_d[k, i, 0], m.p_d[k, i, 1], "-", color=colours[i], lw=1.2)
                ax.plot(m.q[k, i, 0], m.q[k, i, 1], "--", color=colours[i], lw=1.0, label=f"robot {i + 1}")
            ax.set_title(f"{m.variant}: t = {a:g} .. {b:g} s", fontsize=9)
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
            ax.set_aspect("equal", adjustable="datalim")
    axes[0][-1].legend(fontsize=7, loc="best")
    fig.suptitle(f"{entry}: desired (solid) and actual (dashed) paths")
    return save_figure(fig, out / f"paths-{entry}", fmt, dpi)


def _index(out: Path, groups: dict[str, list[Measured]], fmt: str, dpi: int) -> Path:
    fig, axes = plt.subplots(len(groups) + 1, 1, figsize=(8, 2.4 * (len(groups) + 1)), sharex=True, squeeze=False)
    top = axes[0][0]
    for entry, runs in groups.items():
        for m in runs:
            if m.variant == NOMINAL:
                top.plot(m.t, m.series["I"], lw=1.2, label=entry)
    top.set_title("I(t) (3.54), nominal gains", fontsize=9)
    top.legend(fontsize=7, ncol=2)
    _symlog(top, np.concatenate([m.series["I"] for r in groups.values() for m in r]))
    for (entry, runs), (ax,) in zip(groups.items(), axes[1:], strict=True):
        for k, m in enumerate(runs):
            ax.plot(m.t, m.series["I"], STYLES[k % len(STYLES)], lw=1.1, label=m.variant)
        ax.set_title(f"I(t): {entry}", fontsize=9)
        ax.legend(fontsize=7)
        _symlog(ax, np.concatenate([m.series["I"] for m in runs]))
    for (ax,) in axes:
        ax.set_ylabel("I [m²]")
    axes[-1][0].set_xlabel("t [s]")
    return save_figure(fig, out / "index_I", fmt, dpi)


def _errors(out: Path, groups: dict[str, list[Measured]], fmt: str, dpi: int) -> Path:
    fig, axes = plt.subplots(len(groups), 2, figsize=(11, 2.6 * len(groups)), sharex=True, squeeze=False)
    for (entry, runs), row in zip(groups.items(), axes, strict=True):
        for col, (key, label) in enumerate((("e_rms", "RMS_i ‖e_i‖ [m]"), ("sigma_max", "max ‖σ_ij‖ [m]"))):
            ax = row[col]
            for k, m in enumerate(runs):
                ax.plot(m.t, m.series[key], STYLES[k % len(STYLES)], lw=1.1, label=m.variant)
            _symlog(ax, np.concatenate([m.series[key] for m in runs]))
            ax.set_ylabel(label)
            ax.set_title(entry, fontsize=9)
        row[0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle("tracking (left) and coordination (right) errors")
    return save_figure(fig, out / "errors", fmt, dpi)


def _summary(out: Path, groups: dict[str, list[Measured]], fmt: str, dpi: int) -> Path:
    variants = list(dict.fromkeys(m.variant for r in groups.values() for m in r))
    x = np.arange(len(groups))
    width = 0.8 / max(1, len(variants))
    fig, axes = plt.subplots(3, 1, figsize=(max(8.0, 1.3 * len(groups)), 9), sharex=True)
    panels = (
        ("tracking_rms_m", "RMS ‖e‖ [m]"),
        ("coordination_rms_m", "RMS max ‖σ‖ [m]"),
        ("effort", "∫Σ(v²+ω²)dt [m²/s + rad²/s]"),
    )
    for ax, (key, label) in zip(axes, panels, strict=True):
        for k, v in enumerate(variants):
            ys = [next((m.numbers[key] for m in r if m.variant == v), np.nan) for r in groups.values()]
            ax.bar(x + (k - (len(variants) - 1) / 2) * width, np.asarray(ys, dtype=float), width, label=v)
        ax.set_ylabel(label, fontsize=8)
    axes[-1].set_xticks(x, list(groups), rotation=20, ha="right", fontsize=8)
    axes[0].legend(fontsize=7)
    return save_figure(fig, out / "summary", fmt, dpi)


def plot_comparison(
    out: Path, measured: list[Measured], spans: list[tuple[float, float]], *, fmt: str = "png", dpi: int = 110
) -> list[Path]:
    """Write the figures into out as fmt (png, svg, pdf) at dpi; return their paths."""
    groups = _by_entry(measured)
    written = [_paths(out, entry, runs, spans, fmt, dpi) for entry, runs in groups.items()]
    return [*written, *(f(out, groups, fmt, dpi) for f in (_index, _errors, _summary))]


__all__ = ["plot_comparison"]
