"""Scripted agents, a watcher and a supervisor over the in-memory bus, for the supervisor's tests.

Every test runs on one VirtualClock (`run`): the loop's time jumps to the next timer whenever every
task waits, so a timeout (`until`'s 2 s, `run`'s 5 s, the supervisor's own) is virtual time, the
same on an idle machine and on one with two busy loops beside it.
"""

from __future__ import annotations

import asyncio
import contextvars
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Any, TypeVar

from swarm.runtime.bus import MemoryBus, MemoryNetwork, Query, Sample
from swarm.runtime.clock import LocalClock, RealClock, VirtualClock
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import (
    AgentState,
    Clock,
    Control,
    Decoder,
    Event,
    Perturb,
    PerturbAck,
    Reference,
    StateLog,
    Tick,
    encode,
)
from swarm.runtime.supervisor.supervisor import Supervisor, SupervisorOptions
from swarm.scenario import Scenario, load_scenario

T = TypeVar("T")
DT = 0.002

#: The VirtualClock whose loop `run` is running (a Setup made there gives it to its supervisor).
_LOOP_CLOCK: contextvars.ContextVar[VirtualClock] = contextvars.ContextVar("loop_clock")


def small(**changes: Any) -> Scenario:
    """thesis-4.3.1 (3 robots) cut to 5 ticks of 2 ms."""
    base: dict[str, Any] = {"duration_s": 5 * DT, "dt_s": DT, "perturbations": []}
    return load_scenario("thesis-4.3.1").replace(**{**base, **changes})


class FakeAgent:
    """An agent as the supervisor sees it: a liveliness token, a hello, states, a perturb queryable."""

    def __init__(self, net: MemoryNetwork, keys: Keys, agent: int, *, auto: bool = True) -> None:
        self.bus, self.keys, self.id, self.auto = net.session(), keys, agent, auto
        self.seq = 0
        self.ticks: list[Tick] = []
        self.clocks: list[Clock] = []
        self.perturbs: list[Perturb] = []
        self.stopped: Control | None = None
        self.run: str | None = None  # set: ignore Ticks of other runs (as real agents do)
        self.bus.subscribe(keys.tick, self._on_tick)
        self.bus.subscribe(keys.clock, lambda s: self.clocks.append(Decoder(Clock).decode(s.payload)))
        self.bus.subscribe(keys.control, self._on_control)
        self.bus.queryable(keys.agent_perturb(agent), self._on_perturb)
        self.token: Any = None

    def join(self, hello: bool = True) -> None:
        self.token = self.bus.token(self.keys.alive(self.id))
        if hello:
            self.state(-1)

    def leave(self) -> None:
        self.token.close()

    def state(
        self,
        tick: int,
        neighbours: tuple[int, ...] = (),
        *,
        seq: int | None = None,
        t: float | None = None,
        **extra: Any,
    ) -> None:
        """Publish a state (seq: the next one unless given; t: the tick's time unless given)."""
        self.seq = self.seq + 1 if seq is None else seq
        msg = AgentState(
            agent=self.id,
            seq=self.seq,
            tick=tick,
            t=max(tick, 0) * DT if t is None else t,
            x=float(self.id),
            y=0.0,
            theta=0.0,
            e_x=0.1,
            e_y=0.0,
            theta_e=0.0,
            input_tick=tick,
            neighbours=list(neighbours),
            **extra,
        )
        payload = encode(msg)
        self.bus.put(self.keys.state(self.id), payload)
        self.bus.put(self.keys.log(self.id), encode(StateLog(agent=self.id, states=[payload])))  # lockstep

    def _on_tick(self, s: Sample) -> None:
        tick: Tick = Decoder(Tick).decode(s.payload)
        if self.run is not None and tick.run != self.run:
            return
        self.ticks.append(tick)
        if self.auto:
            for k in range(tick.k, tick.final + 1):
                self.state(k)

    def _on_control(self, s: Sample) -> None:
        self.stopped = Decoder(Control).decode(s.payload)

    def _on_perturb(self, q: Query) -> None:
        msg: Perturb = Decoder(Perturb).decode(q.payload)
        self.perturbs.append(msg)
        t = msg.t_apply if msg.t_apply is not None else 0.0
        q.reply(q.key, encode(PerturbAck(agent=self.id, applied=True, t=t, tick=0, x=0.0, y=0.0)))


class Watcher:
    """Everything the supervisor publishes on its events and reference keys."""

    def __init__(self, net: MemoryNetwork, keys: Keys) -> None:
        self.bus = net.session()
        self.events: list[Event] = []
        self.references: list[Reference] = []
        self.bus.subscribe(keys.events, lambda s: self.events.append(Decoder(Event).decode(s.payload)))
        self.bus.subscribe(keys.reference, lambda s: self.references.append(Decoder(Reference).decode(s.payload)))

    def kinds(self) -> list[str]:
        return [e.kind for e in self.events]


async def until(condition: Callable[[], bool], timeout_s: float = 2.0) -> None:
    """Let the loop run until condition holds (polled every ms of the loop's time)."""
    for _ in range(int(timeout_s / 0.001)):
        if condition():
            return
        await asyncio.sleep(0.001)
    raise AssertionError("condition not reached")


def has_length(items: list[Any], n: int) -> Callable[[], bool]:
    return lambda: len(items) == n


async def settle(rounds: int = 20) -> None:
    """Let every callback handed to the loop run (the supervisor has nothing left to do)."""
    for _ in range(rounds):
        await asyncio.sleep(0)


def run(main: Callable[[], Coroutine[Any, Any, T]]) -> T:
    """main() to its end, within 5 s, on a fresh VirtualClock's loop."""
    clock = VirtualClock()
    token = _LOOP_CLOCK.set(clock)
    try:
        return clock.run(asyncio.wait_for(main(), 5.0))
    finally:
        _LOOP_CLOCK.reset(token)


class ReadClock(RealClock):
    """A LocalClock that reads its time from `now` (mission time 20x the loop's, say) while its
    waits last what they ask in the event loop's own seconds: the supervisor then looks at a fast
    clock less often in that clock's time, and a scripted second goes by in 50 ms of the loop's
    (virtual) time."""

    def __init__(self, now: Callable[[], float]) -> None:
        self._now = now

    def now(self) -> float:
        return self._now()


class Setup:
    """A supervisor on its own session, three scripted agents, a watcher. Lockstep grants one tick
    per Tick unless window_ticks says otherwise (the tests script agents tick by tick). kw: the
    SupervisorOptions; monotonic: the supervisor's time read from this function (a ReadClock);
    without it, the VirtualClock of `run` (a RealClock outside it)."""

    def __init__(
        self,
        tmp_path: Path,
        scenario: Scenario,
        mode: str = "lockstep",
        *,
        auto: bool = True,
        monotonic: Callable[[], float] | None = None,
        **kw: Any,
    ) -> None:
        self.net = MemoryNetwork()
        self.keys = Keys(scenario.formation)
        self.watch = Watcher(self.net, self.keys)
        self.bus: MemoryBus = self.net.session()
        clock: LocalClock = ReadClock(monotonic) if monotonic is not None else _LOOP_CLOCK.get(RealClock())
        options = SupervisorOptions(**{"window_ticks": 1, "clock": clock, **kw})
        self.sup = Supervisor(scenario, mode, self.bus, tmp_path, options)
        self.agents = {i: FakeAgent(self.net, self.keys, i, auto=auto) for i in range(1, 4)}

    async def start(self) -> asyncio.Future[dict[str, Any]]:
        """Run the supervisor; return once it has declared everything ("ready")."""
        task = asyncio.ensure_future(self.sup.run())
        await until(lambda: "ready" in self.watch.kinds())
        return task

    def join_all(self) -> None:
        for a in self.agents.values():
            a.join()
