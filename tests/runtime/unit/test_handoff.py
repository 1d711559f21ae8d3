"""Handoff: samples from Zenoh's threads to the loop, one scheduled drain per burst."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from swarm.runtime.bus.handoff import Handoff


class Soon:
    """A loop stand-in: what call_soon_threadsafe was given, run when told."""

    def __init__(self) -> None:
        self.pending: list[Callable[[], None]] = []

    def __call__(self, fn: Callable[[], None]) -> None:
        self.pending.append(fn)

    def run(self) -> None:
        while self.pending:
            self.pending.pop(0)()


def test_a_burst_is_one_drain_and_one_list_for_consume_all() -> None:
    soon, bursts = Soon(), []
    h: Handoff[int] = Handoff(soon, consume_all=bursts.append)
    for x in range(5):
        h.push(x)
    assert len(soon.pending) == 1  # one wake-up for the whole burst
    soon.run()
    assert bursts == [[0, 1, 2, 3, 4]]
    h.push(5)
    soon.run()
    assert bursts == [[0, 1, 2, 3, 4], [5]]


def test_one_item_at_a_time_with_a_budget_and_a_bounded_backlog() -> None:
    soon, got = Soon(), []
    h: Handoff[int] = Handoff(soon, got.append, capacity=4, budget=2)
    for x in range(6):
        h.push(x)
    assert h.overflow == 2  # 0 and 1 pushed out: memory stays bounded
    soon.pending.pop(0)()
    assert got == [2, 3]  # the budget: the rest in the next drain, scheduled by this one
    soon.run()
    assert got == [2, 3, 4, 5]


def test_exactly_one_consumer() -> None:
    with pytest.raises(ValueError, match="consume"):
        Handoff(Soon())
    with pytest.raises(ValueError, match="consume"):
        Handoff(Soon(), print, consume_all=print)
