"""A node's B robots on the bus, one tick at a time: what they are made of, wired together.

    neighbour states in (inlet.py) -> own error, law, plant (fleet.py) -> states out (outlet.py)
    realtime tick (realtime.py): at t_k, on the freshest states heard
    lockstep tick (lockstep.py): on the tick-k states, waited for at the barrier (barrier.py)
    every bus handle (wiring.py): one ExitStack, closed in close()

A formation with car-likes (core.exchanges == 2, swarm/core/step.py) exchanges twice per tick in
lockstep: after the neighbour choice each robot publishes its e_i' (core.act_speed) in a second
state of the same tick (stage 1) and waits for its neighbours' before it steers. In realtime the
steering uses the e_j' of the neighbours' latest states (like every other realtime datum, of the
age they have). The [safety] filter sees every robot heard within its sensing radius.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

from swarm.runtime.bus import Bus
from swarm.runtime.clock import LocalClock, MissionClock, RealClock
from swarm.runtime.node.barrier import Barrier
from swarm.runtime.node.fleet import Fleet
from swarm.runtime.node.health import Health
from swarm.runtime.node.inlet import Inlet
from swarm.runtime.node.lockstep import LockstepTick
from swarm.runtime.node.outlet import Outlet
from swarm.runtime.node.peers import PeerTable
from swarm.runtime.node.realtime import RealtimeTick
from swarm.runtime.node.wiring import Wiring
from swarm.runtime.protocol.admission import Inbound
from swarm.runtime.protocol.formation import FormationView
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import Tick


class Robots:
    def __init__(
        self,
        bus: Bus,
        keys: Keys,
        ids: list[int],
        view: FormationView,
        options: Any,
        mission: MissionClock,
        inbound: Inbound,
        peers: PeerTable,
        resume: dict[int, tuple[float, float, float]] | None = None,
        clock: LocalClock | None = None,
    ) -> None:
        self.bus, self.keys, self.ids, self.peers, self.mission = bus, keys, ids, peers, mission
        self.health = Health()
        self.fleet = Fleet(ids, view, options, keys, inbound, self.health, resume)
        self.wiring = Wiring(bus, keys, ids, view, options.state_inbox)
        self.barrier = Barrier(clock or RealClock(), ids, inbound.drop)
        self.inlet = Inlet(keys, self.fleet, peers, inbound, mission, self.health, self.barrier)
        self.outlet = Outlet(bus, keys, self.fleet, self.wiring, self.health, mission, inbound)
        self.lockstep = LockstepTick(self.fleet, peers, self.barrier, self.outlet)
        self.realtime = RealtimeTick(
            self.fleet, peers, self.wiring, self.inlet, self.outlet, self.health, options.max_age_s
        )

    @property
    def view(self) -> FormationView:
        return self.fleet.view

    def retune(self, view: FormationView) -> None:
        self.fleet.retune(view)
        self.wiring.retune(view)

    def declare(self, soon: Callable[..., None], on_perturb: Callable[..., None], now: Callable[[], float]) -> None:
        """Everything on the bus (wiring.py); `soon` hands a callback to the loop, `on_perturb(i, query)`."""
        self.wiring.declare(soon, self.inlet.take, on_perturb, now, self.fleet.plants.pose)
        self.outlet.declared(now)

    def close(self) -> None:
        self.outlet.flush_log()
        self.wiring.close()

    def hello(self) -> None:
        self.outlet.hello()

    def peer_left(self, j: int) -> None:
        self.barrier.left(j)

    def queue_perturbation(self, agent: int, query: Any) -> None:
        ready = self.mission.ready
        self.fleet.queue_perturbation(agent, query, self.mission.now() if ready else self.fleet.k * self.view.period_s)

    def hold(self, seconds: float) -> None:
        self.fleet.hold(seconds)

    def realtime_tick(self, k: int, t: float, halted: bool = False) -> None:
        self.realtime.tick(k, t, halted)

    async def lockstep_window(self, tick: Tick, stop: asyncio.Event) -> None:
        await self.lockstep.window(tick, stop)
