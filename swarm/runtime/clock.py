"""The one clock of the runtime: every wait of the agent node, the supervisor and the drivers goes
through a LocalClock, and mission time is derived from it.

LocalClock: `now()` (seconds on a monotonic clock of this host), and the waits built on the event
loop whose time it is: `sleep_until`, `wait` (an event, with a timeout) and `call_later`.
RealClock is the host's monotonic clock, the one asyncio's default loop keeps. VirtualClock is
time that moves only when told (`advance`: a stall or work) or, when it runs the event loop
itself (`VirtualClock.run`), whenever every task waits: the loop then jumps straight to the next
timer, like trio's MockClock with autojump. Over the in-memory bus a whole formation runs on it,
instantly and deterministically (a 60-s realtime mission in well under a second of wall time).

MissionClock: mission time on this host's local clock.

offset = max over recent samples of (t_mission_sent - t_local_received): latency only ever makes
a sample late, so the largest offset is the best estimate. Wall clocks are never used, so hosts
with skewed clocks still agree on mission time.
"""

from __future__ import annotations

import asyncio
import selectors
import time
from collections import deque
from collections.abc import Callable, Coroutine
from typing import Any, Protocol, TypeVar

T = TypeVar("T")


class Timer(Protocol):
    def cancel(self) -> None: ...


class LocalClock(Protocol):
    def now(self) -> float:
        """Seconds on a monotonic clock of this host (callable from any thread)."""
        ...

    async def sleep_until(self, t: float, wake: asyncio.Event | None = None) -> None:
        """Return at local time t, or earlier once `wake` is set."""
        ...

    async def wait(self, event: asyncio.Event, timeout_s: float | None) -> bool:
        """Wait for `event` at most timeout_s (None: for ever); whether it was set."""
        ...

    def call_later(self, delay_s: float, fn: Callable[..., object], *args: object) -> Timer:
        """Call fn(*args) on the running loop after delay_s."""
        ...


class _LoopWaits:
    """Waits on the running event loop, whose time must be this clock's now()."""

    def now(self) -> float:
        raise NotImplementedError

    async def sleep_until(self, t: float, wake: asyncio.Event | None = None) -> None:
        delay = t - self.now()
        if delay <= 0:
            await asyncio.sleep(0)
        elif wake is None:
            await asyncio.sleep(delay)
        else:
            await self.wait(wake, delay)

    async def wait(self, event: asyncio.Event, timeout_s: float | None) -> bool:
        if event.is_set():
            return True
        if timeout_s is None:
            await event.wait()
            return True
        try:
            await asyncio.wait_for(event.wait(), timeout=max(0.0, timeout_s))
        except TimeoutError:
            return event.is_set()
        return True

    def call_later(self, delay_s: float, fn: Callable[..., object], *args: object) -> Timer:
        return asyncio.get_running_loop().call_later(delay_s, fn, *args)


class RealClock(_LoopWaits):
    """The host's monotonic clock (asyncio's default loop keeps the same one)."""

    def now(self) -> float:
        return time.monotonic()


class VirtualClock(_LoopWaits):
    """Time that moves only when told (advance) or, in the loop of run(), when every task waits."""

    def __init__(self, start: float = 0.0) -> None:
        self.t = start

    def now(self) -> float:
        return self.t

    def advance(self, seconds: float) -> None:
        """Time passes at once (a stall, or work that takes this long)."""
        self.t += seconds

    def run(self, main: Coroutine[Any, Any, T]) -> T:
        """Run `main` to completion on an event loop whose time is this clock and jumps to the next
        timer whenever nothing is ready. Everything must run on that loop: a thread's work (a real
        network, a thread pool) does not hold virtual time back."""
        loop = _VirtualTimeLoop(self)
        try:
            return loop.run_until_complete(main)
        finally:
            try:
                loop.run_until_complete(loop.shutdown_asyncgens())
            finally:
                loop.close()


class _JumpingSelector(selectors.DefaultSelector):
    """The selector of a virtual-time loop: I/O ready now is served; otherwise, instead of blocking
    until the next timer, the clock jumps to it."""

    clock: VirtualClock

    def select(self, timeout: float | None = None) -> list[tuple[selectors.SelectorKey, int]]:
        ready = super().select(0)
        if ready or timeout == 0:
            return ready
        if timeout is None:  # no timer at all: only another thread can wake us
            return super().select(None)
        self.clock.t += timeout
        return []


class _VirtualTimeLoop(asyncio.SelectorEventLoop):
    def __init__(self, clock: VirtualClock) -> None:
        selector = _JumpingSelector()
        selector.clock = clock
        self._virtual_clock = clock
        super().__init__(selector)

    def time(self) -> float:
        return self._virtual_clock.t


class MissionClock:
    """offset = max over recent samples of (t_mission_sent - t_local_received): latency only ever
    makes a sample late, so the largest offset is the best estimate.

    Once synchronised, a sample may move the offset only within `jump_s` plus `slew` seconds per
    second of local time since the last accepted one: a forged or broken clock message that would
    jump mission time is refused (observe returns False), never adopted.
    """

    def __init__(
        self,
        monotonic: Callable[[], float] = time.monotonic,
        window: int = 64,
        jump_s: float = 0.25,
        slew: float = 1e-3,
    ) -> None:
        self._mono = monotonic
        self._samples: deque[float] = deque(maxlen=window)
        self._offset: float | None = None
        self._last_accepted = 0.0
        self.jump_s = jump_s
        self.slew = slew
        self.refused = 0

    def observe(self, t_mission: float, received_at: float | None = None) -> bool:
        recv = self._mono() if received_at is None else received_at
        o = t_mission - recv
        if self._offset is not None:
            allowed = self.jump_s + self.slew * max(0.0, recv - self._last_accepted)
            if abs(o - self._offset) > allowed:
                self.refused += 1
                return False
        self._samples.append(o)
        self._offset = max(self._samples)
        self._last_accepted = recv
        return True

    def set_origin(self, t_mission: float = 0.0) -> None:
        """Declare the current instant to be mission time t_mission (the supervisor's own clock)."""
        self._samples.clear()
        self._offset = None
        self.observe(t_mission)

    def local_now(self) -> float:
        """This host's local (monotonic) time."""
        return self._mono()

    @property
    def ready(self) -> bool:
        return self._offset is not None

    def now(self) -> float:
        if self._offset is None:
            raise RuntimeError("mission clock not synchronised yet")
        return self._mono() + self._offset

    def at(self, local: float) -> float:
        """Mission time at a monotonic instant of this host."""
        if self._offset is None:
            raise RuntimeError("mission clock not synchronised yet")
        return local + self._offset

    def local_time_of(self, t_mission: float) -> float:
        """The monotonic instant at which mission time reaches t_mission."""
        if self._offset is None:
            raise RuntimeError("mission clock not synchronised yet")
        return t_mission - self._offset
