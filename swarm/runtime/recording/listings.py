"""The recorder's neighbour listings, kept sparse: what the robots listed at each tick, as sorted
flat indices.

A tick's *listing* is the sorted int array of flat indices i * N + j (0-based) of "robot i listed
robot j at that tick", each once (swarm.core.graph's listing form); the mutual graph and the edge
events between ticks are computed from it by swarm.core.graph without an (N, N) array. Sparse
because dense is too big: a thousand robots' 900 ticks as a (ticks, N, N) bool array would be
900 MB, where their listings are a few thousand entries a tick.

A neighbour list is kept as it came, per tick and robot, and a tick's lists are folded into its
listing when something reads the tick, or every FOLD_EVERY lists.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from itertools import chain
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from swarm.core.graph import BoolArray, SparseAdjacency, edge_keys, listed_both, mutual_entries
from swarm.core.metrics import LARGE_N

#: Neighbour lists kept as they came (not yet folded into their ticks' listings) at most.
FOLD_EVERY = 8192
#: The largest N x N of the lookup table listed_both is given (16 MB: 4096 robots).
SCRATCH_MAX = 2**24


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


class Listings:
    """What each of n robots listed at each of `steps` ticks (see the module docstring)."""

    def __init__(self, steps: int, n: int) -> None:
        self.steps, self.n = steps, n
        self._key = np.dtype(np.int32) if n * n < 2**31 else np.dtype(np.int64)
        # _listed[k]: tick k's listing; _new[k][i]: robot i's ids (1-based, as received) not yet in it.
        self._listed: list[NDArray[np.int64] | None] = [None] * steps
        self._new: dict[int, dict[int, Sequence[int]]] = {}
        self._unfolded = 0
        self._scratch = np.zeros(n * n, dtype=bool) if n * n <= SCRATCH_MAX else None  # for listed_both

    def put(self, k: int, i: int, neighbours: Sequence[int]) -> None:
        """Robot i's neighbour ids at tick k (replacing an earlier list of the same tick)."""
        new = self._new.get(k)
        if new is None:
            new = self._new[k] = {}
        new[i] = neighbours
        self._unfolded += 1
        if self._unfolded >= FOLD_EVERY:
            self.fold()

    def fold(self, first: int = 0, last: int | None = None) -> None:
        """Fold the neighbour lists received for ticks first .. last (None: all) into the listings."""
        due = [k for k in self._new if first <= k and (last is None or k <= last)]
        for k in due:
            rows = self._new.pop(k)
            self._unfolded -= len(rows)
            self._listed[k] = fold_listing(self._listed[k], rows, self.n).astype(self._key, copy=False)

    def keys(self, k: int) -> NDArray[np.int64]:
        """Tick k's listing (folded), as int64 flat indices i * n + j."""
        k = range(self.steps)[k]  # negative ticks count from the end, as an array's index would
        self.fold(k, k)
        keys = self._listed[k]
        return np.empty(0, dtype=np.int64) if keys is None else keys.astype(np.int64, copy=False)

    def _dense(self, keys: NDArray[np.int64]) -> BoolArray:
        out = np.zeros(self.n * self.n, dtype=bool)
        out[keys] = True
        return out.reshape(self.n, self.n)

    def listing(self, k: int) -> BoolArray:
        """(N, N): what each robot listed at tick k (i used j; ids outside 1 .. N left out)."""
        return self._dense(self.keys(k))

    def mutual_keys(self, k: int) -> NDArray[np.int64]:
        return mutual_entries(self.keys(k), self.n, self._scratch)

    def mutual(self, k: int) -> BoolArray:
        """The communication graph of tick k: the edges both ends listed."""
        return self._dense(self.mutual_keys(k))

    def edge_keys(self, k: int) -> NDArray[np.int64]:
        """Tick k's undirected edges (i < j, 0-based) as sorted i * n + j."""
        return edge_keys(self.mutual_keys(k), self.n)

    def one_sided(self) -> Iterator[tuple[int, NDArray[np.int64]]]:
        """(k, the entries i * n + j of tick k where i listed j and j did not list i), every tick."""
        self.fold()
        for k, keys in enumerate(self._listed):
            if keys is not None and keys.size:
                wide = keys.astype(np.int64, copy=False)
                yield k, wide[~listed_both(wide, self.n, self._scratch)]

    def adjacency(self, ticks: int) -> BoolArray | SparseAdjacency:
        """Run.adjacency of ticks 0 .. ticks - 1: the mutual graphs, (ticks, N, N). Dense up to
        LARGE_N robots; above, a SparseAdjacency (each tick's (N, N) built when indexed), which is
        all the results need there (swarm.results goes per sample past LARGE_N)."""
        self.fold()
        entries = [self.mutual_keys(k) for k in range(ticks)]
        if self.n > LARGE_N:
            return SparseAdjacency(self.n, entries)
        return np.asarray(SparseAdjacency(self.n, entries))

    def write_csv(
        self,
        path: Path,
        has_input: NDArray[np.bool_],
        cells: Mapping[tuple[int, int], tuple[int, int]],
        period_s: float,
    ) -> None:
        """neighbours.csv: t,agent,neighbours,cell, a row per robot and tick it sent an input for
        (`has_input` (steps, n)).

        neighbours: the space-separated ids agent coupled with at tick t; cell: "cx cy", the cell
        it listened around at t (`cells` (tick, index) -> cell: partitioned key space only, else empty).
        """
        self.fold()
        n = self.n
        with path.open("w") as fh:
            fh.write("t,agent,neighbours,cell\n")
            for k in np.flatnonzero(has_input.any(axis=1)).tolist():
                keys = self.keys(k)
                rows, cols = np.divmod(keys, n)
                ids = (cols + 1).astype(str).tolist()
                bounds = np.searchsorted(rows, np.arange(n + 1)).tolist()  # robot i's ids: [bounds[i], bounds[i + 1])
                t = f"{k * period_s:.9f}"
                lines = []
                for i in np.flatnonzero(has_input[k]).tolist():
                    c = cells.get((k, i))
                    cell = f"{c[0]} {c[1]}" if c else ""
                    lines.append(f"{t},{i + 1},{' '.join(ids[bounds[i] : bounds[i + 1]])},{cell}\n")
                fh.write("".join(lines))
