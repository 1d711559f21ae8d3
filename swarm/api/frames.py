"""A run as pandas DataFrames: the robots' samples in long form, and the graph's links.

states: one row per robot per recorded sample, columns STATE_COLUMNS (robot ids 1..N; v, omega as
the law commanded them, v_applied, omega_applied after the actuator limits (3.35)).
edges, as intervals (the default): one row per stretch of samples during which the undirected
link (i, j), i < j, existed (both robots coupled, the only coupling the theory covers): i, j,
t_from (its first sample), t_to (its last sample, inclusive). As samples: one row (t, i, j) per
sample and link.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Literal, NamedTuple

import numpy as np
import pandas as pd

from swarm.core.geometry import FloatArray
from swarm.core.graph import AdjacencySeries, BoolArray, true_pairs
from swarm.core.run import Run as CoreRun

STATE_COLUMNS = (
    *("t", "robot", "x", "y", "theta", "x_d", "y_d", "theta_d", "e_x", "e_y", "theta_e"),
    *("v", "omega", "v_applied", "omega_applied"),
)
EDGE_INTERVAL_COLUMNS = ("i", "j", "t_from", "t_to")
EDGE_SAMPLE_COLUMNS = ("t", "i", "j")
EdgeForm = Literal["intervals", "samples"]


class Frames(NamedTuple):
    """to_pandas()'s two frames: ``states, edges = run.to_pandas()``."""

    states: pd.DataFrame
    edges: pd.DataFrame


def state_frame(run: CoreRun, present: BoolArray | None = None) -> pd.DataFrame:
    """The long-form frame of every robot's samples (with `present` (T, N), only those recorded)."""
    steps, n = run.t.size, run.size
    columns: dict[str, FloatArray | np.ndarray] = {
        "t": np.repeat(run.t, n),
        "robot": np.tile(np.arange(1, n + 1), steps),
        "x": run.q[..., 0].ravel(),
        "y": run.q[..., 1].ravel(),
        "theta": run.q[..., 2].ravel(),
        "x_d": run.p_d[..., 0].ravel(),
        "y_d": run.p_d[..., 1].ravel(),
        "theta_d": run.theta_d.ravel(),
        "e_x": run.e[..., 0].ravel(),
        "e_y": run.e[..., 1].ravel(),
        "theta_e": run.theta_e.ravel(),
        "v": run.v.ravel(),
        "omega": run.omega.ravel(),
        "v_applied": run.v_applied.ravel(),
        "omega_applied": run.omega_applied.ravel(),
    }
    frame = pd.DataFrame(columns)
    if present is not None:
        frame = frame[present.ravel()].reset_index(drop=True)
    return frame


def _links(adjacency: AdjacencySeries, k: int) -> set[tuple[int, int]]:
    """The mutual links (i, j), i < j, 1-based, of sample k."""
    a = np.asarray(adjacency[k], dtype=bool)
    i, j = true_pairs(a & a.T)
    keep = i < j
    return set(zip((i[keep] + 1).tolist(), (j[keep] + 1).tolist(), strict=True))


def _change_samples(adjacency: AdjacencySeries, steps: int) -> Iterator[int]:
    """0 and every sample whose adjacency differs from the one before."""
    if isinstance(adjacency, np.ndarray):
        changed = np.any(adjacency[1:] != adjacency[:-1], axis=(1, 2))
        yield from [0, *(np.flatnonzero(changed) + 1).tolist()] if steps else []
        return
    before: set[tuple[int, int]] | None = None
    for k in range(steps):
        now = _links(adjacency, k)
        if now != before:
            yield k
        before = now


def edge_frame(run: CoreRun, form: EdgeForm = "intervals") -> pd.DataFrame:
    """The graph's links over the run, as intervals or as samples (see the module docstring)."""
    t, steps = run.t, run.t.size
    if form not in ("intervals", "samples"):
        raise ValueError(f"edges={form!r}: give 'intervals' or 'samples'")
    starts = list(_change_samples(run.adjacency, steps))
    rows: list[tuple[float | int, ...]] = []
    opened: dict[tuple[int, int], int] = {}
    for c, k in enumerate(starts):
        end = starts[c + 1] if c + 1 < len(starts) else steps  # the links hold over samples k .. end - 1
        links = _links(run.adjacency, k)
        if form == "samples":
            rows += [(float(t[s]), i, j) for s in range(k, end) for i, j in sorted(links)]
            continue
        for pair in sorted(set(opened) - links):
            rows.append((*pair, float(t[opened.pop(pair)]), float(t[k - 1])))
        for pair in sorted(links - set(opened)):
            opened[pair] = k
    if form == "samples":
        return pd.DataFrame(rows, columns=list(EDGE_SAMPLE_COLUMNS))
    rows += [(*pair, float(t[k]), float(t[-1])) for pair, k in sorted(opened.items())]
    frame = pd.DataFrame(rows, columns=list(EDGE_INTERVAL_COLUMNS))
    return frame.sort_values(["t_from", "i", "j"], ignore_index=True)
