"""Handing samples from Zenoh's threads to the event loop: one wake-up per burst, not per sample.

A burst of states arriving together (one Zenoh batch, or several peers at once) costs one
call_soon_threadsafe (one write to the loop's self-pipe) instead of one per state.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class Handoff(Generic[T]):
    """Items from any thread to a consumer on the loop: at most one drain scheduled at a time.

    At most `capacity` items wait (an item pushed beyond that pushes the oldest out: counted in
    `overflow`, memory stays bounded under a flood); one drain takes at most `budget` items and
    schedules the next, so other callbacks (a clock task, a timer) run between bursts.
    """

    def __init__(
        self,
        soon: Callable[..., None],
        consume: Callable[[T], None] | None = None,
        capacity: int = 65536,
        budget: int = 0,
        consume_all: Callable[[list[T]], None] | None = None,
    ) -> None:
        """consume takes one item at a time; consume_all (instead) each drain's items in one list."""
        if (consume is None) == (consume_all is None):
            raise ValueError("Handoff: give consume (one item at a time) or consume_all (a list per drain)")
        self._soon = soon
        self._consume = consume
        self._consume_all = consume_all
        self._items: deque[T] = deque(maxlen=capacity)
        self._scheduled = False
        self._budget = budget
        self.overflow = 0

    def push(self, item: T) -> None:
        """From any thread."""
        items = self._items
        if len(items) == items.maxlen:
            self.overflow += 1
        items.append(item)
        if not self._scheduled:
            self._scheduled = True
            self._soon(self._drain)

    def _drain(self) -> None:
        # Cleared before draining: an item pushed meanwhile schedules the next drain itself.
        self._scheduled = False
        items = self._items
        n = len(items) if self._budget <= 0 else min(len(items), self._budget)
        if self._consume_all is not None:
            self._consume_all([items.popleft() for _ in range(n)])
        elif self._consume is not None:
            for _ in range(n):
                self._consume(items.popleft())
        if items and not self._scheduled:
            self._scheduled = True
            self._soon(self._drain)


class Stamped:
    """Realtime, one robot per process: states filed with their arrival time, taken in at the tick
    (a deque append on Zenoh's thread; no loop wake-up), so delivery latency is measured."""

    def __init__(self, now: Callable[[], float], capacity: int) -> None:
        self._now = now
        self.items: deque[tuple[str, bytes, float]] = deque(maxlen=capacity)

    def push(self, key: str, payload: bytes) -> None:
        self.items.append((key, payload, self._now()))

    def drain(self) -> list[tuple[str, bytes, float]]:
        out = []
        items = self.items
        while items:
            out.append(items.popleft())
        return out
