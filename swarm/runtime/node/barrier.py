"""Lockstep's barrier: the tick-k states a node's robots still wait for, and the wait for them.

The lockstep tick says whom it waits for (`expect`), the inlet crosses off each sender whose state
comes (`arrived`), a peer whose token goes is not waited for (`left`), a stop ends the wait
(`release`). A peer silent past the timeout (live token, no state: hung) is not waited for on that
tick, as the supervisor stops waiting for it too; the timer runs on the node's clock.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable

from swarm.runtime.clock import LocalClock
from swarm.runtime.protocol.cadence import PEER_TIMEOUT_PERIODS, PEER_TIMEOUT_S
from swarm.runtime.protocol.messages import AgentState

log = logging.getLogger("swarm.agent")


class Barrier:
    def __init__(self, clock: LocalClock, ids: list[int], drop: Callable[[str], None]) -> None:
        self.clock, self.ids, self._drop = clock, ids, drop
        self.waiting: tuple[int, int, set[int]] | None = None  # (tick, stage, ids still missing)
        self._waiter: asyncio.Future[str] | None = None
        self._slowest_wait = 0.0

    @property
    def missing(self) -> set[int]:
        return set() if self.waiting is None else self.waiting[2]

    def expect(self, k: int, stage: int, missing: set[int]) -> None:
        """Wait for the tick-k states (of `stage` or later) of these robots."""
        self.waiting = (k, stage, missing)

    def arrived(self, msg: AgentState) -> None:
        """An admitted state: cross its sender off the tick's missing set."""
        w = self.waiting
        if w is not None and msg.tick == w[0] and msg.stage >= w[1] and msg.agent in w[2]:
            w[2].discard(msg.agent)
            if not w[2]:
                self._resolve("arrived")

    def left(self, j: int) -> None:
        """A peer's token went: it is not waited for any more."""
        if self.waiting is not None and j in self.waiting[2]:
            self.waiting[2].discard(j)
            if not self.waiting[2]:
                self._resolve("arrived")

    def release(self) -> None:
        """A stop ends a wait at once."""
        self._resolve("stopped")

    async def wait(self, period_s: float) -> None:
        """Until every expected state has come, or the timeout; then nothing is awaited. One future
        per wait (no tasks): this is on every lockstep tick's critical path."""
        w = self.waiting
        if w is None or not w[2]:
            self.waiting = None
            return
        timeout = max(PEER_TIMEOUT_S, PEER_TIMEOUT_PERIODS * period_s, 10 * self._slowest_wait)
        waiter: asyncio.Future[str] = asyncio.get_running_loop().create_future()
        self._waiter = waiter
        timer = self.clock.call_later(timeout, _resolve, waiter, "timeout")
        started = self.clock.now()
        try:
            outcome = await waiter
        finally:
            timer.cancel()
            self._waiter = None
        if outcome == "arrived":
            self._slowest_wait = max(self._slowest_wait, self.clock.now() - started)
        elif outcome == "timeout":
            silent = sorted(self.missing)
            log.warning(
                "agents %s: no tick-%d state from %s within %.3g s: going on without them",
                self.ids,
                w[0],
                silent,
                timeout,
            )
            for _ in silent:
                self._drop("peer_timeout")
        self.waiting = None

    def _resolve(self, outcome: str) -> None:
        if self._waiter is not None:
            _resolve(self._waiter, outcome)


def _resolve(waiter: asyncio.Future[str], value: str) -> None:
    if not waiter.done():
        waiter.set_result(value)
