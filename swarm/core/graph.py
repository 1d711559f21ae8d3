"""Communication graphs: fixed ones, range (disc) graphs with hysteresis, and their algebra.

An adjacency is an (N, N) bool array, symmetric with a false diagonal: an edge counts for
both ends or for neither (the theorems need C_ij = C_ji on mutual edges).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm.core.geometry import FloatArray

BoolArray = NDArray[np.bool_]


def empty_graph(n: int) -> BoolArray:
    return np.zeros((n, n), dtype=bool)


def complete_graph(n: int) -> BoolArray:
    return ~np.eye(n, dtype=bool)


def chain_graph(n: int) -> BoolArray:
    """1 - 2 - ... - N (robot ids are 1-based; indices here are 0-based)."""
    return edge_graph(n, [(i, i + 1) for i in range(n - 1)])


def ring_graph(n: int) -> BoolArray:
    adj = chain_graph(n)
    if n > 2:
        adj[0, n - 1] = adj[n - 1, 0] = True
    return adj


def edge_graph(n: int, edges: Iterable[tuple[int, int]]) -> BoolArray:
    """Undirected graph from 0-based index pairs."""
    adj = empty_graph(n)
    for i, j in edges:
        if i == j:
            raise ValueError(f"edge ({i + 1}, {j + 1}) is a self-loop; a robot is not its own neighbour")
        adj[i, j] = adj[j, i] = True
    return adj


def distances(positions: ArrayLike) -> FloatArray:
    """Pairwise distances (N, N) of positions (N, 2)."""
    p = np.asarray(positions, dtype=float)
    return np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)


def distances_from(point: ArrayLike, positions: ArrayLike) -> FloatArray:
    """Distances (K,) from one point to positions (K, 2), with the very arithmetic of distances()."""
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    return np.linalg.norm(np.asarray(point, dtype=float)[None, :] - p, axis=-1)


def range_graph(
    positions: ArrayLike, radius_m: float, hysteresis_m: float = 0.0, previous: BoolArray | None = None
) -> BoolArray:
    """Disc graph with hysteresis: an edge appears below radius_m and goes above radius_m + hysteresis_m.

    Both ends decide from the same pair distance, so the result is symmetric by construction.
    """
    d = distances(positions)
    near = in_range(d, previous if previous is not None else np.zeros(d.shape, dtype=bool), radius_m, hysteresis_m)
    np.fill_diagonal(near, False)
    return near


def in_range(d: FloatArray, was_edge: BoolArray, radius_m: float, hysteresis_m: float) -> BoolArray:
    """The range rule with hysteresis for distances d: d < R, or an existing edge with d <= R + h."""
    return (d < radius_m) | (was_edge & (d <= radius_m + hysteresis_m))


def connected_components(adj: BoolArray) -> list[list[int]]:
    """Connected components as sorted lists of 0-based indices."""
    n = adj.shape[0]
    if n > 64:  # a thousand robots: the graph search in C (same components, same order)
        from scipy.sparse import csr_array
        from scipy.sparse.csgraph import connected_components as scc

        _, labels = scc(csr_array(np.asarray(adj, dtype=bool)), directed=False)
        groups: dict[int, list[int]] = {}
        for k, label in enumerate(labels.tolist()):
            groups.setdefault(label, []).append(k)
        return sorted(groups.values(), key=lambda c: c[0])
    seen = np.zeros(n, dtype=bool)
    components: list[list[int]] = []
    for start in range(n):
        if seen[start]:
            continue
        stack, comp = [start], []
        seen[start] = True
        while stack:
            k = stack.pop()
            comp.append(k)
            for nb in np.flatnonzero(adj[k] & ~seen):
                seen[nb] = True
                stack.append(int(nb))
        components.append(sorted(comp))
    return components


def is_connected(adj: BoolArray) -> bool:
    return len(connected_components(adj)) == 1


def laplacian(weights: ArrayLike) -> FloatArray:
    """Weighted Laplacian L = D - W (Definition C.3) of an (N, N) weight matrix, zero diagonal."""
    w = np.array(weights, dtype=float)
    np.fill_diagonal(w, 0.0)
    return np.diag(w.sum(axis=1)) - w


def edge_list(adj: BoolArray) -> list[tuple[int, int]]:
    """Undirected edges (i < j) of an adjacency, 0-based."""
    i, j = np.nonzero(adj)  # row-major, so (i, j) with i < j come out in triu's order
    keep = i < j
    return list(zip(i[keep].tolist(), j[keep].tolist(), strict=True))


def true_pairs(a: BoolArray) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """np.nonzero of a sparse (N, N) boolean matrix, in the same (row-major) order, found through
    its 8-byte words first: a thousand robots' matrix of a few thousand entries in ~0.2 ms, not ~2-8."""
    flat = np.ascontiguousarray(a).reshape(-1)
    whole = flat.size // 8 * 8
    words = np.flatnonzero(flat[:whole].view(np.uint64))
    idx = (words[:, None] * 8 + np.arange(8)).reshape(-1)
    idx = np.concatenate((idx[flat[idx]], whole + np.flatnonzero(flat[whole:])))
    n = a.shape[1]
    return idx // n, idx % n


def mutual_pairs(listed: BoolArray) -> set[tuple[int, int]]:
    """The undirected edges (i < j, 0-based) both ends of which list each other in listed (N, N)."""
    i, j = true_pairs(listed)
    keep = (i < j) & listed[j, i]
    return set(zip(i[keep].tolist(), j[keep].tolist(), strict=True))


def pair_events(t: float, before: set[tuple[int, int]] | None, after: set[tuple[int, int]]) -> list[dict[str, object]]:
    """edge_events between two edge sets (as mutual_pairs gives), in edge_events' order."""
    before = before or set()
    return [{"t": t, "kind": "edge-added", "agents": [i + 1, j + 1]} for i, j in sorted(after - before)] + [
        {"t": t, "kind": "edge-removed", "agents": [i + 1, j + 1]} for i, j in sorted(before - after)
    ]


def edge_events(t: float, before: BoolArray | None, after: BoolArray) -> list[dict[str, object]]:
    """edge-added / edge-removed events between two adjacencies (robot ids 1-based)."""
    changed = after.copy() if before is None else after ^ before
    pairs = edge_list(changed)  # few per tick: the N x N work is one xor and one scan
    added = [(i, j) for i, j in pairs if after[i, j]]
    removed = [(i, j) for i, j in pairs if not after[i, j]]
    return [{"t": t, "kind": "edge-added", "agents": [i + 1, j + 1]} for i, j in added] + [
        {"t": t, "kind": "edge-removed", "agents": [i + 1, j + 1]} for i, j in removed
    ]


def mutual(listed: BoolArray) -> BoolArray:
    """The edges both ends list: listed[..., i, j] & listed[..., j, i] (the only coupling the theory covers)."""
    return listed & np.swapaxes(listed, -1, -2)
