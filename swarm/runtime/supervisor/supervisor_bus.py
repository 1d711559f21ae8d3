"""The supervisor's side of the bus: its state, what it puts, and what it does with what arrives.

Inbound, on the event loop (bus callbacks hand everything to it with on_loop):
    states          through the trust boundary (swarm.runtime.protocol.intake.StateIntake) into the roster,
                    the Recorder and the stream; realtime states heard before the run started are
                    evidence that the formation runs already (mission.RunningFormation: adoption)
    liveliness      joins and leaves (each a new sequence epoch of that agent), as events
    tick, clock,    anything this supervisor did not put there is refused: counted, and an Event
    control         "refused" at most once per reason per second (intake.Refusals)
    queries         the reference (with the robots' last poses, `resume`), perturbations, retunes
swarm.runtime.supervisor.supervisor builds the run on this: waiting, ticks or clock, adoption, the outcome.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import msgspec

from swarm.runtime.bus import Bus, Publisher, Query, Sample
from swarm.runtime.bus.handoff import Handoff
from swarm.runtime.clock import MissionClock
from swarm.runtime.protocol.intake import MAX_SEQ_STEP, WINDOW_S, OwnMessages, Refusals, StateIntake
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import (
    MAX_LOG_STATES,
    AgentState,
    Decoder,
    Dropped,
    Event,
    Perturb,
    PerturbAck,
    Reference,
    StateLog,
)
from swarm.runtime.protocol.messages import encode as _encode
from swarm.runtime.recording.recorder import Recorder
from swarm.runtime.recording.stream import FLUSH_S, StreamWriter
from swarm.runtime.supervisor.mission import Mission, Roster, RunningFormation, retuned
from swarm.scenario import Scenario
from swarm.scenario.conditions import Violation

log = logging.getLogger("swarm.supervisor")

CLOCK_HZ = 20.0
METRICS_HZ = 5.0

_PERTURB, _ACK, _LOG = Decoder(Perturb), Decoder(PerturbAck), Decoder(StateLog)
#: Logs waiting to be taken in at most (beyond: the oldest are dropped, counted as "backlog"), and
#: how many one turn of the event loop takes in.
LOG_BACKLOG = 16384
DRAIN_BUDGET = 64


class SupervisorError(RuntimeError):
    """The run could not go on (agents missing, all gone or silent); `summary` is what was written."""

    summary: dict[str, Any] | None = None


def on_loop(loop: asyncio.AbstractEventLoop, fn: Callable[..., None]) -> Callable[..., None]:
    """A bus callback (any thread) that runs fn on the event loop; dropped once the loop has closed."""

    def callback(*args: Any) -> None:
        try:
            loop.call_soon_threadsafe(fn, *args)
        except RuntimeError:  # the loop has closed: the process is shutting down
            pass

    return callback


class SupervisorBus:
    def __init__(
        self,
        scenario: Scenario,
        mode: str,
        bus: Bus,
        out_dir: Path,
        period_s: float | None,
        monotonic: Callable[[], float],
        run_id: str,
        max_seq_step: int | None,
        window_s: float | None,
    ) -> None:
        if mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be lockstep or realtime, not {mode!r}")
        self.scenario = scenario
        self.mode = mode
        self.bus = bus
        self.keys = Keys(scenario.formation)
        self.out_dir = out_dir
        self.period_s = period_s if period_s is not None else (scenario.dt_s if mode == "lockstep" else 0.02)
        self.mission = Mission(scenario, self.period_s)
        self.mono = monotonic
        self.run_id = run_id
        self.allowed: tuple[str, ...] = ()
        self.clock = MissionClock(monotonic)  # set when the run starts or is adopted
        self.revision = 1
        self.recorder = Recorder(scenario, self.period_s)
        self.roster = Roster(scenario.size)
        self.alive = self.roster.alive  # live agents (the roster's set)
        step = max_seq_step if max_seq_step is not None else MAX_SEQ_STEP
        self.intake = StateIntake(self.keys, scenario.size, max_seq_step=step, window_s=window_s or WINDOW_S)
        self.dropped = self.intake.dropped  # states this supervisor did not record, by reason
        self.own = OwnMessages(self.keys, run_id)
        self.refusals = Refusals()
        self.watch = RunningFormation()
        self.issued_k = -1  # lockstep: the last tick granted
        self.done_k = -1  # lockstep: the last tick every waited-for agent has reported
        self.last_state_t: dict[int, float] = {}  # mission time each agent's last state was accepted
        # ... and that state's own time: an absence is a stretch of mission time with no state from
        # it, so a backlog delivered late (a router stalled on a dead link, a host short of CPU) that
        # fills the stretch was no absence, however late it came
        self.last_state_made: dict[int, float] = {}
        self.revision_of: dict[int, int] = {}  # the reference revision of each agent's last accepted state
        self.stream: StreamWriter | None = None
        self._counters_written: tuple[dict[str, int], dict[str, int]] | None = None
        self.requested = "completed"  # what the run is heading for: "interrupted", "aborted" override
        self.ran_to_end = False
        self.error: str | None = None
        self.violations: list[Violation] = []
        self.segments = 1  # this supervisor's segment of the run's stream
        self.adopted_at_t: float | None = None
        # Adopted: the stretches of mission time nobody recorded (swarm.runtime.recording.recovery.unsupervised);
        # unknown stretches (no earlier segment on disk) are [{"from_t": None, "to_t": adopted_at_t, ...}].
        self.unsupervised: list[dict[str, Any]] = []
        self.flush_s = FLUSH_S
        self.changed = asyncio.Event()
        self.stop = asyncio.Event()
        self.closed = False
        self._tasks: set[asyncio.Future[None]] = set()
        self._pub: dict[str, Publisher] = {}
        self.states_in: Handoff[Sample] | None = None

    def interrupt(self) -> None:
        """Ctrl-C / SIGTERM: stop now; the recording is still written."""
        self.requested = "interrupted"
        self.stop.set()
        self.changed.set()  # wake a wait at once

    # ---- references, time, output ----

    def reference_message(self) -> Reference:
        scenario_json = self.scenario.model_dump_json()
        return Reference(
            revision=self.revision, scenario_json=scenario_json, mode=self.mode, period_s=self.period_s, run=self.run_id
        )

    def mission_time(self) -> float:
        """Lockstep: the time of the tick in progress (the first not complete); realtime: the mission
        clock (0 before the run)."""
        if self.mode == "lockstep":
            return max(min(self.done_k + 1, self.mission.lockstep_ticks[-1]), 0) * self.period_s
        return self.clock.now() if self.clock.ready else 0.0

    @property
    def t0(self) -> float | None:
        """The local (monotonic) instant of mission time 0; None before the run started or was adopted."""
        return self.clock.local_time_of(0.0) if self.clock.ready else None

    def _put(self, key: str, msg: msgspec.Struct) -> None:
        if self.closed:  # late callbacks after the run put nothing
            return
        payload = _encode(msg)
        if key in self.own.kinds:
            self.own.sent(key, payload)
        self._pub[key].put(payload)

    def _event(self, kind: str, agents: list[int], t: float | None = None, **detail: Any) -> None:
        ev = {"t": self.mission_time() if t is None else t, "kind": kind, "agents": agents, **detail}
        self.recorder.events.append(ev)
        if self.stream is not None:
            self.stream.event(ev)
        self._put(self.keys.events, Event(t=ev["t"], kind=kind, agents=agents, detail=detail))

    def _publish_edge_events(self, events: list[dict[str, Any]]) -> None:
        for ev in events:
            self._put(self.keys.events, Event(t=ev["t"], kind=ev["kind"], agents=ev["agents"]))

    def _publish_metrics(self, k: int) -> None:
        self._put(self.keys.metrics, self.recorder.metrics(k, self.alive, self.dropped, self.mode))

    # ---- inbound (on the event loop) ----

    def _on_state(self, sample: Sample) -> None:
        s = self.intake.decode(sample.key, sample.payload)
        if s is not None:
            self._take(s, sample.payload)

    def _take(self, s: AgentState, payload: bytes) -> None:
        if self.mode == "realtime" and not self.clock.ready and s.tick >= 0:
            self.watch.see(s, payload, self.mono())  # a formation that runs already
            self.changed.set()
            return
        if self.mode == "lockstep":
            admitted = self.intake.admit(s, self.mission_time(), self.issued_k)
        else:
            admitted = self.intake.admit(s, self.mission_time() if self.clock.ready else None)
        if admitted:
            self._accept(s, payload)

    def _on_log(self, sample: Sample) -> None:
        """Lockstep: an agent's states since its last log, each taken as if it came on its state key."""
        try:
            msg: StateLog = _LOG.decode(sample.payload)
        except Dropped as exc:
            self.dropped[exc.reason] += 1
            return
        if msg.agent != self.keys.agent_of(sample.key) or not 1 <= msg.agent <= self.scenario.size:
            self.dropped["unknown_sender"] += 1
            return
        if len(msg.states) > MAX_LOG_STATES:
            self.dropped["oversized"] += 1
            return
        agent, decode = msg.agent, self.intake.decode_from  # the sender is the log's: no key to parse per state
        if self.mode == "realtime" and not self.clock.ready:  # states before the run: each as _take does
            for payload in msg.states:
                if (s := decode(agent, payload)) is not None:
                    self._take(s, payload)
            return
        # The mission time once per log: lockstep's moves only when the run loop completes a tick,
        # realtime's by the microseconds this loop takes. Otherwise each state as _take, _accept take it.
        now = self.mission_time()
        last_tick = self.issued_k if self.mode == "lockstep" else None
        admit, record = self.intake.admit, self._record
        taken = False
        for payload in msg.states:
            if (s := decode(agent, payload)) is not None and admit(s, now, last_tick):
                record(s, payload, now)
                taken = True
        if taken:
            self.changed.set()

    def _accept(self, s: AgentState, payload: bytes) -> None:
        self._record(s, payload, self.mission_time())
        self.changed.set()

    def _record(self, s: AgentState, payload: bytes, now: float) -> None:
        """Record an admitted state, heard at mission time `now` (the clock's, if it is ready)."""
        agent, tick = s.agent, s.tick
        if tick < 0 or self.mode == "lockstep":
            self.roster.report(agent, tick)  # tick < 0: hello, ready for tick 0
        if tick >= 0 and self.clock.ready:
            self.last_state_t[agent] = now
            self.last_state_made[agent] = s.t
            self.revision_of[agent] = s.ref_revision
            if self.roster.heard(agent):
                self._event("agent-resumed", [agent], t=min(s.t, now))
        if (drops := self.recorder.receive(s)) is not None:
            self._event("messages-dropped", [agent], counts=drops)
        if self.stream is not None:
            self.stream.state(payload, s.t)

    def _on_alive(self, sample: Sample) -> None:
        agent = self.keys.agent_of(sample.key)
        if agent is None or not 1 <= agent <= self.scenario.size:
            return
        if sample.kind == "put":
            if self.roster.join(agent):
                self._new_epoch(agent)
                if self.clock.ready:  # rejoined during the run: silent only counting from now
                    self.last_state_t[agent] = self.last_state_made[agent] = self.mission_time()
                self._event("agent-joined", [agent])
        elif self.roster.leave(agent):
            self._new_epoch(agent)
            self._event("agent-left", [agent])
        self.changed.set()

    def _new_epoch(self, agent: int) -> None:
        self.intake.epoch(agent)
        self.recorder.new_epoch(agent)

    def _on_command(self, sample: Sample) -> None:
        forged = self.own.forged(sample.key, sample.payload)
        if forged is None:
            return
        reason, why = forged
        detail = self.refusals.note(reason, self.mono(), why=why, key=sample.key)
        if detail is not None:
            log.warning("supervisor: refused a message on %s (%s, %s)", sample.key, reason, why)
            self._event("refused", [], **detail)

    def _on_reference_query(self, query: Query) -> None:
        msg = self.reference_message()
        msg.alive = sorted(self.alive)
        msg.resume = self.recorder.resume()
        query.reply(self.keys.reference, _encode(msg))

    def _on_perturb_query(self, query: Query) -> None:
        task = asyncio.ensure_future(self._perturb_on_demand(query))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    def _on_set_reference(self, query: Query) -> None:
        try:
            self.scenario = retuned(self.scenario, query.payload, self.period_s, self.allowed)
        except Exception as exc:  # every refusal goes back to the asker
            query.reply_err(json.dumps({"ok": False, "error": str(exc)}).encode())
            return
        self.revision += 1
        self.recorder.retune(self.scenario)
        if self.stream is not None:
            self.stream.reference(self.revision, self.scenario.model_dump_json(), self.mission_time())
        self._put(self.keys.reference, self.reference_message())
        self._event("reference-changed", [], revision=self.revision)
        query.reply(self.keys.set_reference, json.dumps({"ok": True, "revision": self.revision}).encode())

    async def _forward_perturb(self, msg: Perturb) -> PerturbAck:
        key = self.keys.agent_perturb(msg.agent)
        return await _ask(self.bus, key, msg, 5.0, f"agent {msg.agent} did not acknowledge")

    async def _perturb_on_demand(self, query: Query) -> None:
        try:
            msg: Perturb = _PERTURB.decode(query.payload)
            if msg.agent not in self.alive:
                ack = PerturbAck(agent=msg.agent, applied=False, error=f"agent {msg.agent} is not running")
            else:
                ack = await self._forward_perturb(msg)
                if ack.applied:
                    self._event("perturbation", [msg.agent], t=ack.t, dx_m=msg.dx, dy_m=msg.dy, source="command")
        except Dropped as exc:
            ack = PerturbAck(agent=0, applied=False, error=f"bad perturbation request ({exc.reason})")
        query.reply(self.keys.perturb, _encode(ack))

    # ---- setup ----

    def _declare(self, stack: contextlib.ExitStack, loop: asyncio.AbstractEventLoop) -> None:
        k, bus = self.keys, self.bus
        for key in (k.reference, k.events, k.metrics, k.tick, k.clock):
            self._pub[key] = pub = bus.publisher(key)
            stack.enter_context(pub)
        stack.enter_context(bus.token(k.supervisor_alive))
        # The agents' logs (a few states each, not one message per state): one loop wake-up per burst,
        # taken in slices so the clock and the metrics keep their turn.
        self.states_in = Handoff(lambda fn: on_loop(loop, fn)(), self._on_log, LOG_BACKLOG, DRAIN_BUDGET)
        stack.enter_context(bus.subscribe(k.all_logs, self.states_in.push))
        stack.enter_context(bus.watch_alive(k.all_alive, on_loop(loop, self._on_alive)))
        for key in (k.tick, k.clock, k.control):  # its own, and anyone else's: refused
            stack.enter_context(bus.subscribe(key, on_loop(loop, self._on_command)))
        stack.enter_context(bus.queryable(k.reference, on_loop(loop, self._on_reference_query)))
        stack.enter_context(bus.queryable(k.perturb, on_loop(loop, self._on_perturb_query)))
        stack.enter_context(bus.queryable(k.set_reference, on_loop(loop, self._on_set_reference)))


async def request_perturbation(
    bus: Bus, formation: str, agent: int, dx: float, dy: float, timeout_s: float = 10.0
) -> PerturbAck:
    """Ask the supervisor to displace a robot now; returns the agent's acknowledgement."""
    msg, silence = Perturb(agent=agent, dx=dx, dy=dy), f"no supervisor of formation {formation!r} answered"
    return await _ask(bus, Keys(formation).perturb, msg, timeout_s, silence)


async def _ask(bus: Bus, key: str, msg: Perturb, timeout_s: float, silence: str) -> PerturbAck:
    """Request a perturbation at key: the first acknowledgement, or a refusal saying `silence`."""
    for reply in await bus.request(key, _encode(msg), timeout_s=timeout_s):
        if reply.ok:
            try:
                ack: PerturbAck = _ACK.decode(reply.payload)
                return ack
            except Dropped:
                break
    return PerturbAck(agent=msg.agent, applied=False, error=silence)


__all__ = ["CLOCK_HZ", "METRICS_HZ", "SupervisorBus", "SupervisorError", "on_loop", "request_perturbation"]
