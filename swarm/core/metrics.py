"""Formation metrics: I(t) (3.54), V(t) (4.15, 4.35, 4.50, 4.65), error norms, phases, settle times.

Pure functions of arrays; ``summarise`` collects them for a recorded run.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from swarm.core.errors import pairwise_coordination_errors
from swarm.core.geometry import FloatArray
from swarm.core.graph import AdjacencySeries
from swarm.core.laws import LawConfig

IntArray = NDArray[np.int64]


#: Pairs (samples x N x N) whose differences one call holds at once; longer series go in chunks.
PAIR_BUDGET = 4_000_000
#: Above this many robots the all-pairs metrics go sample by sample through scipy's pdist (each
#: unordered pair once, in C): a thousand robots' run in seconds instead of minutes. Below it the
#: vectorised (T, N, N) forms are faster. Both give the same figures up to rounding.
LARGE_N = 64


def _by_chunks(fn: Callable[[slice], FloatArray], samples: int, n: int) -> FloatArray:
    step = max(1, PAIR_BUDGET // max(1, n * n))
    return np.concatenate([fn(slice(k, min(samples, k + step))) for k in range(0, samples, step)])


def _per_sample(fn: Callable[[FloatArray, FloatArray], Any], a: FloatArray, b: FloatArray) -> FloatArray:
    """fn(a[k], b[k]) for every sample of (..., N, 2) arrays, as an array of the leading shape."""
    if a.ndim == 2:
        return np.asarray(float(fn(a, b)))
    flat_a, flat_b = a.reshape(-1, *a.shape[-2:]), b.reshape(-1, *b.shape[-2:])
    return np.array([fn(x, y) for x, y in zip(flat_a, flat_b, strict=True)], dtype=float).reshape(a.shape[:-2])


def closest_pair(xy: FloatArray) -> tuple[float, list[int]]:
    """The smallest distance between two of the positions xy (M, 2) and the pair's indices, in
    increasing order (-1.0 and [] for fewer than two): a k-d tree, O(M log M)."""
    if xy.shape[0] < 2:
        return -1.0, []
    from scipy.spatial import cKDTree  # imported where used: every process would pay ~0.3 s for it

    d, j = cKDTree(xy).query(xy, k=2)
    i = int(np.argmin(d[:, 1]))
    other = int(j[i, 1]) if int(j[i, 1]) != i else int(j[i, 0])  # two robots on one spot: either order
    return float(d[i, 1]), sorted((i, other))


def formation_index(p: FloatArray, l: FloatArray) -> FloatArray:
    """I(t) of (3.54) for N robots: sum over ordered pairs i != j of (|p_i - p_j| - |l_i - l_j|)^2.

    p, l: (..., N, 2) actual positions and desired shape offsets.
    """
    if p.shape[-2] > LARGE_N:
        from scipy.spatial.distance import pdist

        return _per_sample(lambda a, b: 2.0 * np.sum((pdist(a) - pdist(b)) ** 2), p, np.broadcast_to(l, p.shape))
    if p.ndim == 3 and p.shape[0] > 1 and p.shape[0] * p.shape[1] ** 2 > PAIR_BUDGET:
        return _by_chunks(lambda c: formation_index(p[c], l[c]), p.shape[0], p.shape[1])
    dp = np.linalg.norm(p[..., :, None, :] - p[..., None, :, :], axis=-1)
    dl = np.linalg.norm(l[..., :, None, :] - l[..., None, :, :], axis=-1)
    return np.sum((dp - dl) ** 2, axis=(-1, -2))


def lyapunov(law: LawConfig, e: FloatArray, theta_e: FloatArray, c_e: FloatArray, pair_sigma: FloatArray) -> FloatArray:
    """V for the law's theorem, at every sample.

    e (..., N, 2), theta_e (..., N), c_e (N, 2), pair_sigma (..., N, N, 2) with zeros off the graph.
    Nominal laws: (4.15) (with C^e = 0 it is (4.35)). Saturated: (4.50) (C^e = 0: (4.65)); with the
    per-edge normaliser, the ln is taken per edge: 1/2 sum_i (ln(1 + e^T C e) + 1/2 sum_j ln(1 + s^T C s) + th^2).
    """
    sigma = pairwise_coordination_errors_batched(e)
    quad_pair = np.sum(pair_sigma * sigma * sigma, axis=-1)  # (..., N, N)
    quad_e = np.sum(c_e * e * e, axis=-1)  # (..., N)
    th2 = theta_e**2
    if not law.saturated:
        return 0.5 * np.sum(th2 + quad_e + 0.5 * np.sum(quad_pair, axis=-1), axis=-1)
    if law.normaliser == "thesis":
        coupling = 0.5 * np.log1p(np.sum(quad_pair, axis=-1))
    else:
        coupling = 0.5 * np.sum(np.log1p(quad_pair), axis=-1)
    return 0.5 * np.sum(np.log1p(quad_e) + coupling + th2, axis=-1)


def lyapunov_on_edges(
    law: LawConfig, e: FloatArray, theta_e: FloatArray, c_e: FloatArray, i: IntArray, j: IntArray, c_pair: FloatArray
) -> float:
    """`lyapunov` at one sample from the graph's ordered pairs (i, j) only (c_pair (E, 2) their
    C_ij^sigma): the same V without the N x N arrays, for a thousand robots."""
    sigma = e[i] - e[j]
    quad_pair = np.sum(c_pair * sigma * sigma, axis=-1)  # (E,)
    quad_e = np.sum(c_e * e * e, axis=-1)
    th2 = theta_e**2
    n = e.shape[0]
    if not law.saturated:
        return float(0.5 * np.sum(th2 + quad_e + 0.5 * np.bincount(i, quad_pair, minlength=n)))
    per_robot = np.bincount(i, quad_pair if law.normaliser == "thesis" else np.log1p(quad_pair), minlength=n)
    coupling = 0.5 * (np.log1p(per_robot) if law.normaliser == "thesis" else per_robot)
    return float(0.5 * np.sum(np.log1p(quad_e) + coupling + th2))


def pairwise_coordination_errors_batched(e: FloatArray) -> FloatArray:
    """sigma_ij for every pair at every sample: (..., N, 2) -> (..., N, N, 2)."""
    if e.ndim == 2:
        return pairwise_coordination_errors(e)
    return e[..., :, None, :] - e[..., None, :, :]


def tracking_norms(e: FloatArray) -> FloatArray:
    """||e_i||, (..., N)."""
    return np.linalg.norm(e, axis=-1)


def max_coordination_error(e: FloatArray) -> FloatArray:
    """max over all pairs of ||sigma_ij|| (whether or not they are neighbours), (...,)."""
    if e.shape[-2] > LARGE_N:
        from scipy.spatial.distance import pdist

        return _per_sample(lambda a, _: np.max(pdist(a)), e, e)
    if e.ndim == 3 and e.shape[0] > 1 and e.shape[0] * e.shape[1] ** 2 > PAIR_BUDGET:
        return _by_chunks(lambda c: max_coordination_error(e[c]), e.shape[0], e.shape[1])
    return np.max(np.linalg.norm(pairwise_coordination_errors_batched(e), axis=-1), axis=(-1, -2))


def settle_time(t: FloatArray, signal: FloatArray, tolerance: float, t_from: float = 0.0) -> float | None:
    """Time from t_from until signal stays <= tolerance for good; None if it never does."""
    mask = t >= t_from
    ts, xs = t[mask], signal[mask]
    if xs.size == 0:
        return None
    above = np.flatnonzero(xs > tolerance)
    if above.size == 0:
        return 0.0
    if above[-1] == xs.size - 1:
        return None
    return float(ts[above[-1] + 1] - t_from)


def edge_counts(adjacency: AdjacencySeries) -> FloatArray:
    """Undirected edges at each sample: (T, N, N) -> (T,)."""
    return adjacency.sum(axis=(-1, -2)) / 2


def rounded(x: float | None, digits: int = 6) -> float | None:
    """x to `digits` significant digits for a summary; None for None and for NaN or infinities (not JSON)."""
    if x is None:
        return None
    x = float(x)
    return float(f"{x:.{digits}g}") if math.isfinite(x) else None


def phase_starts(events: Iterable[Mapping[str, Any]]) -> list[float]:
    """Where a run's phases begin: t = 0, then every distinct perturbation time, in order."""
    return [0.0, *sorted({float(ev["t"]) for ev in events if ev.get("kind") == "perturbation"})]


def phase_settle_times(
    t: FloatArray, signal: FloatArray, tolerance: float, phase_starts: list[float]
) -> list[dict[str, Any]]:
    """Settle time of a signal in each phase (from 0, then from each perturbation)."""
    out = []
    for k, start in enumerate(phase_starts):
        end = phase_starts[k + 1] if k + 1 < len(phase_starts) else float(t[-1]) + 1.0
        mask = t < end
        out.append({"from_s": start, "settle_s": rounded(settle_time(t[mask], signal[mask], tolerance, start))})
    return out
