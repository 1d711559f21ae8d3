"""Timing drivers: when the node's tick runs. Both call the same node step; neither knows the law.

Lockstep: one tick per Tick(k) from the supervisor, in order. Realtime: t_k = k * period on the
mission clock; the node runs tick k at t_k + phase * period (its release time), with the robots'
states and inputs still those of t_k: a computation delay of the phase, as every tick has one of
its own length. A tick that starts a whole period late or more skips those periods (the robots
hold their last input meanwhile, counted as deadline misses), and a tick that ends more than a
period after its release is a miss too.

Why a phase: processes that all tick at t_k all want the CPU at once. Measured with `swarm launch
demo-lattice -n 1000 --hosts 4 --cell 1.0 --duration 30` at 20 Hz on 2 cores: a host's tick took
21-23 ms at the median (p90 34-36 ms) with every host at t_k, 9.5-10 ms (p90 19-21 ms) with the
hosts at phases 0, 1/4, 1/2, 3/4; deadline misses 2.7 % -> 1.0 %. `swarm launch` spreads its K
robot processes over the period (process k at k/K) unless --aligned.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Awaitable, Callable
from dataclasses import dataclass

from swarm.runtime.clock import LocalClock, MissionClock
from swarm.runtime.protocol.messages import Tick


async def run_lockstep(
    ticks: asyncio.Queue[Tick], step: Callable[[Tick], Awaitable[None]], stop: asyncio.Event
) -> None:
    """Take Ticks in order until stop."""
    stopping = asyncio.ensure_future(stop.wait())
    try:
        while not stop.is_set():
            getter = asyncio.ensure_future(ticks.get())
            await asyncio.wait({getter, stopping}, return_when=asyncio.FIRST_COMPLETED)
            if not getter.done():
                getter.cancel()
                return
            await step(getter.result())
    finally:
        stopping.cancel()


@dataclass
class RealtimeDriver:
    """Ticks at t_k = k * period of mission time, each released at t_k + phase * period (0 <= phase
    < 1). step(k, t_k) runs the tick; hold(seconds) keeps the robots on their last input over
    skipped periods."""

    local: LocalClock
    mission: MissionClock
    period_s: Callable[[], float]
    step: Callable[[int, float], None]
    hold: Callable[[float], None]
    phase: float = 0.0
    misses: int = 0

    def first_tick(self) -> int:
        return max(0, math.ceil(self.mission.now() / self.period_s() - self.phase - 1e-9))

    async def run(self, stop: asyncio.Event, k: int | None = None) -> None:
        k = self.first_tick() if k is None else k
        while not stop.is_set():
            period = self.period_s()
            t_k = k * period
            await self.local.sleep_until(self.mission.local_time_of(t_k + self.phase * period), stop)
            if stop.is_set():
                return
            late = self.mission.now() - t_k - self.phase * period
            if late >= period:
                skipped = int(late // period)
                self.hold(skipped * period)
                self.misses += skipped
                k += skipped
                t_k = k * period
            self.step(k, t_k)
            if self.mission.now() > t_k + (1.0 + self.phase) * period:
                self.misses += 1
            k += 1
