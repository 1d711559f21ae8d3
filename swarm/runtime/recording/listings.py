"""Neighbour listings kept sparse: what robots listed at a tick, as sorted flat indices.

A tick's *listing* is the sorted int array of flat indices i * N + j (0-based) of "robot i listed
robot j at that tick", each once; the mutual graph (an edge where both ends listed each other)
and the edge events between ticks are computed from it without an (N, N) array. A Run's
adjacency past swarm.core.metrics.LARGE_N robots is a SparseAdjacency of such entries, one per
sample. Sparse because dense is too big: a thousand robots' 900 ticks as a (ticks, N, N) bool
array would be 900 MB, where their listings are a few thousand entries a tick.

Pure functions of arrays (numpy only); swarm.runtime.recording.recorder keeps the listings and calls them.
"""

from __future__ import annotations

import operator
from collections.abc import Iterator, Mapping, Sequence
from itertools import chain
from typing import Any

import numpy as np
from numpy.typing import NDArray

from swarm.core.graph import BoolArray


def edge_key_events(
    t: float, before: NDArray[np.int64] | None, after: NDArray[np.int64], n: int
) -> list[dict[str, Any]]:
    """swarm.core.graph.pair_events between two edge sets given as sorted flat indices i * n + j
    (i < j): the same events in the same order, without a set of tuples per tick."""
    if before is None:
        before = np.empty(0, dtype=np.int64)
    if before.size == after.size and np.array_equal(before, after):
        return []
    added = after[~sorted_contains(before, after)]
    removed = before[~sorted_contains(after, before)]
    a_i, a_j = np.divmod(added, n)
    r_i, r_j = np.divmod(removed, n)
    return [
        {"t": t, "kind": "edge-added", "agents": [i + 1, j + 1]}
        for i, j in zip(a_i.tolist(), a_j.tolist(), strict=True)
    ] + [
        {"t": t, "kind": "edge-removed", "agents": [i + 1, j + 1]}
        for i, j in zip(r_i.tolist(), r_j.tolist(), strict=True)
    ]


def sorted_contains(haystack: NDArray[np.int64], needles: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Whether each of needles is in the sorted array haystack."""
    if not haystack.size:
        return np.zeros(needles.shape, dtype=bool)
    at = np.minimum(np.searchsorted(haystack, needles), haystack.size - 1)
    return np.asarray(haystack[at] == needles)


def fold_listing(
    listed: NDArray[np.integer[Any]] | None, rows: Mapping[int, Sequence[int]], n: int
) -> NDArray[np.int64]:
    """A tick's listing (sorted flat indices i * n + j, 0-based: robot i listed j) with the rows
    `rows` (robot index -> its neighbour ids as received, 1-based) put in place of what those robots
    listed before: ids outside 1 .. n are left out, repeated ones count once."""
    owners = np.fromiter(rows.keys(), dtype=np.int64, count=len(rows))
    lists = list(rows.values())
    lens = np.fromiter(map(len, lists), dtype=np.int64, count=len(lists))
    size = int(lens.sum())
    try:
        ids = np.fromiter(chain.from_iterable(lists), dtype=np.int64, count=size)
    except OverflowError:  # an id past int64: outside 1 .. n like every other such one
        ids = np.fromiter((j if 1 <= j <= n else 0 for j in chain.from_iterable(lists)), dtype=np.int64, count=size)
    keep = (ids >= 1) & (ids <= n)
    keys = np.repeat(owners, lens)[keep] * n + (ids[keep] - 1)
    if listed is not None and listed.size:
        old = listed.astype(np.int64, copy=False)
        replaced = np.zeros(n, dtype=bool)
        replaced[owners] = True
        keys = np.concatenate((old[~replaced[old // n]], keys))
    keys.sort()  # np.unique's hashing costs ~20 times a sort of a few thousand
    return keys[np.concatenate(([True], keys[1:] != keys[:-1]))] if keys.size else keys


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
    """The flat indices i * n + j of swarm.core.graph.mutual(listing) from a sorted listing (both
    orders of each edge; a robot that listed itself: its diagonal entry, as mutual gives it)."""
    return keys[listed_both(keys, n, scratch)]


class SparseAdjacency:
    """A (T, N, N) bool adjacency held as each sample's true entries (flat indices i * N + j), not
    T x N x N bytes: Run.adjacency of a large recording (a thousand robots' 900 ticks: 900 MB dense).

    What swarm.io.results asks of it past LARGE_N robots is answered as a dense array would:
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
