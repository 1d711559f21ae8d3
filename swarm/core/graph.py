"""Communication graphs: fixed ones, range (disc) graphs with hysteresis, and their algebra; the
one implementation of mutual edges, components and edge events that the simulator, the
supervisor's recorder (swarm.runtime.recording) and the dashboard (swarm.io.dashboard) share.

An adjacency is an (N, N) bool array, symmetric with a false diagonal: an edge counts for
both ends or for neither (the theorems need C_ij = C_ji on mutual edges). The same graphs come
in three more forms, each for a reader that cannot afford (N, N) arrays:
- a *listing*: the sorted int array of flat indices i * N + j (0-based) of "robot i listed j";
  mutual_entries / edge_keys / edge_key_events work on it (a thousand robots' tick: a few
  thousand entries, not a million bytes);
- neighbour lists by robot id (1-based), as the robots' states carry them: mutual_id_pairs;
- a run's adjacency over time (AdjacencySeries): a (T, N, N) array or a SparseAdjacency.
"""

from __future__ import annotations

import operator
from collections.abc import Iterable, Iterator, Mapping, Sequence
from typing import Any, Protocol, overload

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


def component_labels(n: int, i: NDArray[np.integer[Any]], j: NDArray[np.integer[Any]]) -> NDArray[np.int32]:
    """The component label of each of n robots joined by the undirected edges (i[k], j[k])."""
    from scipy.sparse import coo_array  # here, not at the top: scipy costs every process ~0.3 s to import
    from scipy.sparse.csgraph import connected_components

    graph = coo_array((np.ones(i.shape[0], dtype=bool), (i, j)), shape=(n, n))
    labels: NDArray[np.int32] = connected_components(graph, directed=False)[1]
    return labels


def component_count(n: int, i: NDArray[np.integer[Any]], j: NDArray[np.integer[Any]]) -> int:
    """How many connected components n robots joined by the undirected edges (i[k], j[k]) form."""
    return int(component_labels(n, i, j).max()) + 1 if n else 0


def connected_components(adj: BoolArray) -> list[list[int]]:
    """Connected components as sorted lists of 0-based indices, ordered by their first index."""
    n = adj.shape[0]
    if not n:
        return []
    groups: dict[int, list[int]] = {}
    for k, label in enumerate(component_labels(n, *true_pairs(np.asarray(adj, dtype=bool))).tolist()):
        groups.setdefault(label, []).append(k)
    return sorted(groups.values(), key=lambda c: c[0])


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


def edge_change_events(
    t: float, added: Iterable[tuple[int, int]], removed: Iterable[tuple[int, int]]
) -> list[dict[str, object]]:
    """edge-added events of the pairs `added`, then edge-removed ones of `removed` (0-based pairs in,
    robot ids 1-based out): the one form of an edge event, whichever form the graphs came in."""
    return [{"t": t, "kind": "edge-added", "agents": [i + 1, j + 1]} for i, j in added] + [
        {"t": t, "kind": "edge-removed", "agents": [i + 1, j + 1]} for i, j in removed
    ]


def pair_events(t: float, before: set[tuple[int, int]] | None, after: set[tuple[int, int]]) -> list[dict[str, object]]:
    """edge_events between two edge sets (as mutual_pairs gives), in edge_events' order."""
    before = before or set()
    return edge_change_events(t, sorted(after - before), sorted(before - after))


def edge_events(t: float, before: BoolArray | None, after: BoolArray) -> list[dict[str, object]]:
    """edge-added / edge-removed events between two adjacencies (robot ids 1-based)."""
    changed = after.copy() if before is None else after ^ before
    pairs = edge_list(changed)  # few per tick: the N x N work is one xor and one scan
    return edge_change_events(
        t, [(i, j) for i, j in pairs if after[i, j]], [(i, j) for i, j in pairs if not after[i, j]]
    )


def mutual(listed: BoolArray) -> BoolArray:
    """The edges both ends list: listed[..., i, j] & listed[..., j, i] (the only coupling the theory covers)."""
    return listed & np.swapaxes(listed, -1, -2)


def mutual_id_pairs(lists: Mapping[int, Iterable[int]]) -> tuple[tuple[int, int], ...]:
    """The edges (a < b, robot ids) between the robots of `lists` (id -> the ids it listed) that both
    ends list, in order: mutual() of their neighbour lists, without an N x N matrix."""
    listed = {(a, b) for a, ids in lists.items() for b in ids if b != a and b in lists}
    return tuple(sorted((a, b) for a, b in listed if a < b and (b, a) in listed))


# ---- listings: graphs as sorted flat indices i * n + j (0-based)


def sorted_contains(haystack: NDArray[np.int64], needles: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Whether each of needles is in the sorted array haystack."""
    if not haystack.size:
        return np.zeros(needles.shape, dtype=bool)
    at = np.minimum(np.searchsorted(haystack, needles), haystack.size - 1)
    return np.asarray(haystack[at] == needles)


def listed_both(keys: NDArray[np.int64], n: int, scratch: NDArray[np.bool_] | None = None) -> NDArray[np.bool_]:
    """For each entry i * n + j of a sorted listing, whether j listed i too (i listed i: True).
    With `scratch`, n * n False values (left so), the reverse entries are looked up in it: a few
    thousand in ~0.05 ms, where a binary search of each costs ~1 ms."""
    if not keys.size:
        return np.zeros(0, dtype=bool)
    i, j = np.divmod(keys, n)
    reverse = j * n + i
    if scratch is not None:
        scratch[keys] = True
        both = scratch[reverse]
        scratch[keys] = False
        return both
    return sorted_contains(keys, reverse)


def mutual_entries(keys: NDArray[np.int64], n: int, scratch: NDArray[np.bool_] | None = None) -> NDArray[np.int64]:
    """The flat indices i * n + j of mutual(listing) from a sorted listing (both orders of each
    edge; a robot that listed itself: its diagonal entry, as mutual gives it)."""
    return keys[listed_both(keys, n, scratch)]


def edge_keys(mutual_keys: NDArray[np.int64], n: int) -> NDArray[np.int64]:
    """The undirected edges (i < j) of a mutual listing (mutual_entries) as sorted i * n + j: what
    mutual_pairs gives of the listing, in sorted order."""
    i, j = np.divmod(mutual_keys, n)
    return mutual_keys[i < j]


def edge_key_events(
    t: float, before: NDArray[np.int64] | None, after: NDArray[np.int64], n: int
) -> list[dict[str, object]]:
    """pair_events between two edge sets given as sorted flat indices i * n + j (i < j): the same
    events in the same order, without a set of tuples per tick."""
    if before is None:
        before = np.empty(0, dtype=np.int64)
    if before.size == after.size and np.array_equal(before, after):
        return []
    a_i, a_j = np.divmod(after[~sorted_contains(before, after)], n)
    r_i, r_j = np.divmod(before[~sorted_contains(after, before)], n)
    return edge_change_events(
        t, zip(a_i.tolist(), a_j.tolist(), strict=True), zip(r_i.tolist(), r_j.tolist(), strict=True)
    )


# ---- a run's adjacency over time


class AdjacencySeries(Protocol):
    """A run's adjacency, (T, N, N) bool, as its readers use it: one sample or a run of samples
    at a time, and the entries of each sample counted (edge_counts). A dense (T, N, N) array is
    one; so is SparseAdjacency, which holds each sample's true entries and builds the arrays asked
    for (a thousand robots' 900 samples would be 900 MB dense).
    """

    @property
    def shape(self) -> tuple[int, ...]: ...

    def __len__(self) -> int: ...

    @overload
    def __getitem__(self, key: int, /) -> BoolArray: ...  # sample k: (N, N)

    @overload
    def __getitem__(self, key: slice, /) -> BoolArray: ...  # samples k0:k1: (m, N, N)

    def sum(self, axis: int | tuple[int, ...] | None = None) -> Any: ...  # axis=(-1, -2): (T,) counts


class SparseAdjacency:
    """A (T, N, N) bool adjacency held as each sample's true entries (flat indices i * N + j), not
    T x N x N bytes: Run.adjacency of a large recording (a thousand robots' 900 ticks: 900 MB dense).

    What swarm.results asks of it past swarm.core.metrics.LARGE_N robots is answered as a dense array would:
    a[k] is sample k's (N, N) array (built then), np.sum(a, axis=(-1, -2)) counts each sample's
    entries; anything else (slices, np.asarray, other reductions) goes through the dense form.
    """

    ndim = 3
    dtype = np.dtype(bool)

    def __init__(self, n: int, entries: Sequence[NDArray[np.integer[Any]]]) -> None:
        self.n = n
        self.entries = list(entries)
        self.shape = (len(self.entries), n, n)

    def __len__(self) -> int:
        return len(self.entries)

    def __getitem__(self, key: Any) -> BoolArray:
        if isinstance(key, (int, np.integer)):
            out = np.zeros(self.n * self.n, dtype=bool)
            out[self.entries[range(len(self))[operator.index(key)]]] = True
            return out.reshape(self.n, self.n)
        if isinstance(key, slice):
            ticks = range(len(self))[key]
            out = np.zeros((len(ticks), self.n, self.n), dtype=bool)
            for row, k in enumerate(ticks):
                out[row].reshape(-1)[self.entries[k]] = True
            return out
        return np.asarray(self)[key]

    def __iter__(self) -> Iterator[BoolArray]:
        return (self[k] for k in range(len(self)))

    def __array__(self, dtype: Any = None, copy: bool | None = None) -> np.ndarray:
        out = self[:]
        return out if dtype is None else out.astype(dtype)

    def sum(self, axis: Any = None, dtype: Any = None, out: Any = None, keepdims: bool = False, **kw: Any) -> Any:
        axes = (axis,) if isinstance(axis, int) else tuple(axis) if axis is not None else None
        if axes is not None and sorted(a % 3 for a in axes) == [1, 2] and out is None and not keepdims and not kw:
            counts = np.array([e.size for e in self.entries], dtype=np.int_)
            return counts if dtype is None else counts.astype(dtype)
        return np.asarray(self).sum(axis=axis, dtype=dtype, out=out, keepdims=keepdims, **kw)
