"""The range-partitioned key space: which cell a robot is in, which cells it listens to.

A robot puts its state on its cell's key and listens to the 9 cells around its own: those hold
every point within cell_m of any point of its cell, so with cell_m >= the range, every robot in
range is heard (swarm/scenario/model.py: RangeGraph.cell_m).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

from swarm.runtime.bus import Handle, Publisher

Cell = tuple[int, int]


def cell_of(xy: tuple[float, float], cell_m: float) -> Cell:
    """The square cell of side cell_m holding a position (cells are half-open: [k, k+1) * cell_m)."""
    return (math.floor(xy[0] / cell_m), math.floor(xy[1] / cell_m))


def cells_around(cell: Cell) -> set[Cell]:
    """A cell and its 8 neighbours."""
    cx, cy = cell
    return {(cx + dx, cy + dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)}


class CellListener:
    """Subscriptions to the cells around a node's robots, following them as they move.

    New cells are subscribed before old ones are closed; a robot in a newly heard cell is more
    than cell_m away (outside range) until its states flow.
    """

    def __init__(self, subscribe: Callable[[Cell], Handle]) -> None:
        self._subscribe = subscribe
        self.subs: dict[Cell, Handle] = {}
        self._own: set[Cell] = set()

    def follow(self, cells: Iterable[Cell]) -> None:
        own = set(cells)
        if own == self._own:  # no robot changed cells: most ticks
            return
        self._own = own
        want: set[Cell] = set()
        for c in own:
            want |= cells_around(c)
        for c in want - self.subs.keys():
            self.subs[c] = self._subscribe(c)
        for c in set(self.subs) - want:
            self.subs.pop(c).close()

    def close(self) -> None:
        for h in self.subs.values():
            h.close()
        self.subs.clear()
        self._own = set()


class CellPublisher:
    """One robot's state publisher on its current cell's key; a crossing tick goes out on both cells."""

    def __init__(self, declare: Callable[[Cell], Publisher]) -> None:
        self._declare = declare
        self.cell: Cell | None = None
        self._pub: Publisher | None = None

    def put(self, payload: bytes, cell: Cell) -> None:
        if self._pub is None or self.cell != cell:
            old = self._pub
            self.cell, self._pub = cell, self._declare(cell)
            if old is not None:  # no listener of the old cell loses track of this robot
                old.put(payload)
                old.close()
        self._pub.put(payload)

    def close(self) -> None:
        if self._pub is not None:
            self._pub.close()
            self._pub = None
