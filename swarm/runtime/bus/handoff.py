"""Items from Zenoh's threads to the event loop, through the one bounded queue type (Bounded).

Bounded: a FIFO filled from any thread and drained by one consumer; full, a push drops the oldest
(counted), so memory stays bounded under a flood. The in-memory bus's inboxes, the node's stamped
states and Handoff all hold their items in one. Handoff: one wake-up of the loop per burst, not
per sample (a burst of states arriving together, one Zenoh batch or several peers at once, costs
one call_soon_threadsafe, one write to the loop's self-pipe).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class Bounded(Generic[T]):
    """At most `capacity` items, oldest first; a push beyond that pushes the oldest out (counted in
    `overflow`). deque's append and popleft are atomic, so producers on other threads need no lock:
    a drain takes what it counted, and whatever arrives meanwhile waits for the next one."""

    def __init__(self, capacity: int) -> None:
        self.items: deque[T] = deque(maxlen=capacity)
        self.overflow = 0

    def push(self, item: T) -> None:
        items = self.items
        if len(items) == items.maxlen:
            self.overflow += 1
        items.append(item)

    def drain(self, limit: int = 0) -> list[T]:
        """Up to `limit` items (0: all there are), oldest first."""
        items = self.items
        n = len(items) if limit <= 0 else min(len(items), limit)
        return [items.popleft() for _ in range(n)]

    def __len__(self) -> int:
        return len(self.items)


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
        self._items: Bounded[T] = Bounded(capacity)
        self._scheduled = False
        self._budget = budget

    @property
    def overflow(self) -> int:
        return self._items.overflow

    def push(self, item: T) -> None:
        """From any thread."""
        self._items.push(item)
        if not self._scheduled:
            self._scheduled = True
            self._soon(self._drain)

    def _drain(self) -> None:
        # Cleared before draining: an item pushed meanwhile schedules the next drain itself.
        self._scheduled = False
        items = self._items
        batch = items.drain(self._budget)
        if self._consume_all is not None:
            self._consume_all(batch)
        elif self._consume is not None:
            for item in batch:
                self._consume(item)
        if items and not self._scheduled:
            self._scheduled = True
            self._soon(self._drain)


class Stamped(Bounded[tuple[str, bytes, float]]):
    """Realtime, one robot per process: states filed with their arrival time, taken in at the tick
    (a deque append on Zenoh's thread; no loop wake-up), so delivery latency is measured."""

    def __init__(self, now: Callable[[], float], capacity: int) -> None:
        super().__init__(capacity)
        self._now = now

    def stamp(self, key: str, payload: bytes) -> None:
        self.push((key, payload, self._now()))
