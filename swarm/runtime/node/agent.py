"""An agent node: B robots (one in `swarm agent`, many in `swarm host`) on the bus.

One tick, for all B robots at once (swarm/core/step.py; the node's robots: robots.py):
    neighbour states in (inlet.py, PeerTable) -> observe: own e_i, theta_i^e (fleet.py) -> neighbour
    choice (peers.py) -> act: law, limits, plant step (fleet.py) -> states out (outlet.py)
Lockstep (lockstep.py): a Tick grants ticks k .. last; for each, the node publishes its robots'
states at t_j, waits at the barrier (barrier.py) for the tick-j states of the robots they may
couple with, then acts (the supervisor gets the states in logs, off the critical path). Realtime
(realtime.py): the RealtimeDriver ticks at t_k = k * period of the supervisor's mission clock
with the freshest states heard. This module: the node's own inbound (reference, tick, clock,
control, liveliness; every payload through protocol/admission.py), adoption, the supervisor's
absence, and the two timing modes. Every wait goes through the injected LocalClock.
Each robot keeps its own key, liveliness token, neighbour set and perturbation queryable; robots
of one host hear each other through the bus like any other.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from dataclasses import dataclass

from swarm.runtime import heap
from swarm.runtime.bus import Bus, Sample
from swarm.runtime.clock import LocalClock, MissionClock, RealClock
from swarm.runtime.node.drivers import RealtimeDriver, run_lockstep
from swarm.runtime.node.joining import AgentRefused, fetch_reference, refuse_duplicates, view_of
from swarm.runtime.node.peers import PeerTable
from swarm.runtime.node.robots import Robots
from swarm.runtime.protocol.admission import Inbound
from swarm.runtime.protocol.formation import FormationView
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import Clock, Control, Event, Reference, Tick, encode
from swarm.runtime.protocol.trust import control_problem, tick_problem

log = logging.getLogger("swarm.agent")
#: Lockstep windows held before the node takes them (the supervisor sends one per half window).
TICK_QUEUE = 64


@dataclass(frozen=True)
class AgentOptions:
    max_age_s: float = 0.25
    phase: float = 0.0  # realtime: tick at t_k + phase * period (swarm/runtime/node/drivers.py)
    allow: tuple[str, ...] = ()
    period_s: float | None = None  # realtime loop period instead of the supervisor's
    pose: tuple[float, float, float] | None = None  # one robot's start pose instead of the scenario's
    reference_timeout_s: float = 60.0
    state_inbox: int = 4096  # realtime: states held between two ticks
    max_perturbation_m: float = 5.0  # larger displacement requests are refused
    supervisor_grace_s: float = 5.0  # realtime: run on without the supervisor this long, then halt the robots
    orphan_timeout_s: float = 60.0  # then wait this long for a new supervisor before exiting


class AgentNode:
    def __init__(
        self,
        bus: Bus,
        formation: str,
        ids: list[int],
        options: AgentOptions = AgentOptions(),
        clock: LocalClock | None = None,
    ) -> None:
        self.bus, self.keys, self.ids, self.options = bus, Keys(formation), ids, options
        self.local = clock or RealClock()
        self.mission = MissionClock(self.local.now)
        self.inbound = Inbound(self.local.now)
        self.inbound.on_refused = self._refused
        self.stop = asyncio.Event()
        self.ticks: asyncio.Queue[Tick] = asyncio.Queue(maxsize=TICK_QUEUE)
        self.run_id: str | None = None
        self.next_k = 0
        self.supervisor_lost_at: float | None = None
        self.halted = False
        self.done = False
        self.stop_for_run: str | None = None
        self.changed = asyncio.Event()
        self.pending_reference: Reference | None = None
        self.view: FormationView | None = None
        self.robots: Robots | None = None
        self.peers = PeerTable()
        self.handles = contextlib.ExitStack()  # the node's own subscriptions (its robots': Robots.close)
        self._loop: asyncio.AbstractEventLoop | None = None

    # ---- inbound: callbacks may run on Zenoh's threads; everything is handed to the loop ----

    def _soon(self, fn: object, *args: object) -> None:
        assert self._loop is not None
        try:
            self._loop.call_soon_threadsafe(fn, *args)  # type: ignore[arg-type]
        except RuntimeError:
            pass  # the loop has closed: the process is shutting down

    def _refused(self, reason: str, count: int) -> None:
        """A message refused at a trust boundary: say so on the events key (rate-limited by Inbound)."""
        self._event("refused", by="agent", reason=reason, count=count)

    def _event(self, kind: str, **detail: object) -> None:
        if self.done:
            return  # the session is closing
        t = self.mission.now() if self.mission.ready else 0.0
        self.bus.put(self.keys.events, encode(Event(t=t, kind=kind, agents=self.ids, detail=dict(detail))))

    def _on_reference(self, payload: bytes) -> None:
        msg = self.inbound.decode(Reference, payload)
        if msg is not None and (self.view is None or msg.revision > self.view.revision):
            self.pending_reference = msg
            self.changed.set()

    def _on_tick(self, payload: bytes) -> None:
        if self.view is not None and self.view.mode != "lockstep":
            self.inbound.drop("wrong_mode")  # never queued: nothing would take it
            return
        msg = self.inbound.decode(Tick, payload)
        if msg is None:
            return
        if self.ticks.full():
            self.inbound.drop("queue_full")
            return
        self.ticks.put_nowait(msg)

    def _on_clock(self, payload: bytes, received_at: float) -> None:
        msg = self.inbound.decode(Clock, payload)
        if msg is None or self.run_id is None:
            return  # no reference yet: the supervisor's next sample comes in 50 ms
        if msg.run != self.run_id:
            self.inbound.drop("foreign_run")
        elif not self.mission.observe(msg.t, received_at):
            self.inbound.drop("clock_jump")
        else:
            if self.halted and self.supervisor_lost_at is None:
                # Our run's supervisor is back (its token and its clock: e.g. after a router restart
                # that outlasted the grace); a new supervisor resumes them through its reference.
                self.halted = False
                log.info("agents %s: the supervisor of run %s is back: robots resume", self.ids, msg.run)
                self._event("robots-resumed")
            self.changed.set()

    def _on_control(self, payload: bytes) -> None:
        msg = self.inbound.decode(Control, payload)
        if msg is None or msg.command != "stop":
            return
        if self.run_id is not None and not control_problem(msg, self.run_id):
            log.info("agents %s: stop requested (%s)", self.ids, msg.reason)
            self.stop.set()
        elif self.pending_reference is not None and not control_problem(msg, self.pending_reference.run):
            # A new supervisor's stop may beat its reference: honoured once that reference is adopted
            # (a forged reference is refused, and its stop with it).
            self.stop_for_run = msg.run
        else:
            self.inbound.drop("foreign_run")

    def _on_supervisor(self, s: Sample) -> None:
        if s.kind == "put":
            self.supervisor_lost_at = None
            return
        self.supervisor_lost_at = self.local.now()
        log.warning("agents %s: the supervisor's liveliness token is gone", self.ids)
        self._event("supervisor-lost", grace_s=self.options.supervisor_grace_s)

    def _on_alive(self, s: Sample) -> None:
        j = self.keys.agent_of(s.key)
        if j is None:
            return
        if s.kind == "put":
            self.peers.joined(j)
        else:
            self.peers.left(j)
            if self.robots is not None:
                self.robots.peer_left(j)
        self.changed.set()

    def _on_perturb(self, agent: int, query: object) -> None:
        if self.robots is not None:
            self.robots.queue_perturbation(agent, query)

    # ---- setup ----

    def _declare(self) -> None:
        k, bus, on = self.keys, self.bus, self.handles.enter_context
        on(bus.subscribe(k.reference, lambda s: self._soon(self._on_reference, s.payload)))
        on(bus.subscribe(k.tick, lambda s: self._soon(self._on_tick, s.payload)))
        on(bus.subscribe(k.clock, lambda s: self._soon(self._on_clock, s.payload, self.local.now())))
        on(bus.subscribe(k.control, lambda s: self._soon(self._on_control, s.payload)))
        on(bus.watch_alive(k.all_alive, lambda s: self._soon(self._on_alive, s)))
        on(bus.watch_alive(k.supervisor_alive, lambda s: self._soon(self._on_supervisor, s)))

    async def _fetch_reference(self) -> Reference:
        timeout = self.options.reference_timeout_s
        ref = await fetch_reference(self.bus, self.keys, self.ids, timeout, self.local, self._decode_reference)
        await refuse_duplicates(self.bus, self.keys, self.ids, ref.alive)
        return ref

    def _decode_reference(self, payload: bytes) -> Reference | None:
        self._on_reference(payload)
        return self.pending_reference

    def _adopt_pending(self) -> None:
        msg, self.pending_reference = self.pending_reference, None
        if msg is None:
            return
        view = view_of(msg, self.view, self.ids, self.options)
        if view is None:
            self.inbound.drop("bad_reference")
            return
        self.view = view
        self.run_id = msg.run
        if self.stop_for_run == msg.run:
            log.info("agents %s: stop requested by the supervisor of run %s", self.ids, msg.run)
            self.stop.set()
        if self.halted:
            log.info("agents %s: a supervisor is back (revision %d): robots resume", self.ids, msg.revision)
            self.halted = False
        if self.robots is None:
            resume = {a: (x, y, th) for a, x, y, th, _ in msg.resume if a in self.ids}
            node = (self.bus, self.keys, self.ids, view, self.options, self.mission, self.inbound, self.peers)
            self.robots = Robots(*node, resume, self.local)
        else:
            self.robots.retune(view)
        log.info(
            "agents %s: reference revision %d (%s, period %.4g s)", self.ids, msg.revision, msg.mode, view.period_s
        )

    # ---- the two timing modes, one step ----

    async def _lockstep_window(self, tick: Tick) -> None:
        """A Tick granting ticks tick.k .. tick.final: the next one of our run, on the grid (else
        refused), run by the robots (lockstep.py)."""
        if self.pending_reference is not None and self.pending_reference.revision <= tick.ref_revision:
            self._adopt_pending()
        assert self.robots is not None and self.view is not None and self.run_id is not None
        problem = tick_problem(tick, self.run_id, self.next_k, self.view.period_s)
        if problem:
            self.inbound.drop(problem)
            return
        self.next_k = tick.final + 1
        await self.robots.lockstep_window(tick, self.stop)

    async def _wake_on_stop(self) -> None:
        """A stop ends a wait for peers at once."""
        await self.stop.wait()
        if self.robots is not None:
            self.robots.barrier.release()

    def _realtime_tick(self, k: int, t: float) -> None:
        if self.pending_reference is not None:
            self._adopt_pending()
        assert self.robots is not None
        self._check_supervisor()
        if self.stop.is_set():
            return
        self.robots.health.tick_started(self.local.now())
        self.robots.realtime_tick(k, t, halted=self.halted)

    def _check_supervisor(self) -> None:
        """Realtime without a supervisor: run on for the grace period, then halt, then give up."""
        lost = self.supervisor_lost_at
        if lost is None:
            return
        gone = self.local.now() - lost
        if not self.halted and gone >= self.options.supervisor_grace_s:
            self.halted = True
            log.warning("agents %s: no supervisor for %.3g s: robots halted (v = omega = 0)", self.ids, gone)
            self._event("robots-halted", after_s=gone)
        elif self.halted and gone >= self.options.supervisor_grace_s + self.options.orphan_timeout_s:
            log.warning("agents %s: no supervisor came back: exiting", self.ids)
            self.stop.set()

    async def _run_realtime(self) -> None:
        while not self.mission.ready and not self.stop.is_set():
            self.changed.clear()
            await self.local.wait(self.changed, 0.5)
        if self.stop.is_set():
            return
        assert self.robots is not None
        robots = self.robots
        driver = RealtimeDriver(
            self.local, self.mission, lambda: robots.view.period_s, self._realtime_tick, robots.hold, self.options.phase
        )
        robots.outlet.misses = lambda: driver.misses
        await driver.run(self.stop)

    async def run(self) -> None:
        self._loop = asyncio.get_running_loop()
        with self.handles:
            self._declare()
            self.pending_reference = await self._fetch_reference()
            self._adopt_pending()
            if self.robots is None or self.view is None:
                raise AgentRefused("the supervisor's reference was not valid (see the log)")
            robots = self.robots
            robots.declare(self._soon, self._on_perturb, self.local.now)
            heap.settle()
            robots.hello()
            waker = asyncio.ensure_future(self._wake_on_stop())
            try:
                if self.view.mode == "lockstep":
                    await run_lockstep(self.ticks, self._lockstep_window, self.stop)
                else:
                    await self._run_realtime()
            finally:
                waker.cancel()
                self.done = True
                robots.close()


async def run_agents(
    bus: Bus,
    formation: str,
    ids: list[int],
    options: AgentOptions = AgentOptions(),
    stop: asyncio.Event | None = None,
    clock: LocalClock | None = None,
) -> AgentNode:
    """Run robots `ids` of a formation until the supervisor (or `stop`) says stop."""
    node = AgentNode(bus, formation, ids, options, clock)
    if stop is not None:
        watcher = asyncio.ensure_future(_relay(stop, node.stop))
    try:
        await node.run()
    finally:
        if stop is not None:
            watcher.cancel()
    return node


async def _relay(src: asyncio.Event, dst: asyncio.Event) -> None:
    await src.wait()
    dst.set()


__all__ = ["AgentNode", "AgentOptions", "AgentRefused", "run_agents"]
