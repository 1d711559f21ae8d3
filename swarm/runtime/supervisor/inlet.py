"""What arrives at the supervisor, and what it does with it (on the event loop: bus callbacks hand
everything to it with on_loop):

    states          through the trust boundary (swarm.runtime.protocol.intake.StateIntake) into the roster,
                    the Recorder and the stream; realtime states heard before the run started are
                    evidence that the formation runs already (mission.RunningFormation: adoption)
    liveliness      joins and leaves (each a new sequence epoch of that agent), as events
    tick, clock,    anything this supervisor did not put there is refused: counted, and an Event
    control         "refused" at most once per reason per second (intake.Refusals)
    queries         the reference (with the robots' last poses, `resume`), perturbations, retunes
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging

from swarm.runtime.bus import Bus, Query, Sample
from swarm.runtime.bus.handoff import Handoff
from swarm.runtime.protocol.intake import MAX_SEQ_STEP, WINDOW_S, Refusals, StateIntake
from swarm.runtime.protocol.messages import MAX_LOG_STATES, AgentState, Decoder, Dropped, Perturb, PerturbAck, StateLog
from swarm.runtime.protocol.messages import encode as _encode
from swarm.runtime.supervisor.archive import Archive
from swarm.runtime.supervisor.mission import RunningFormation, retuned
from swarm.runtime.supervisor.outlet import Outlet, on_loop
from swarm.runtime.supervisor.state import RunState, SupervisorOptions

log = logging.getLogger("swarm.supervisor")

_PERTURB, _LOG = Decoder(Perturb), Decoder(StateLog)
#: Logs waiting to be taken in at most (beyond: the oldest are dropped, counted as "backlog"), and
#: how many one turn of the event loop takes in.
LOG_BACKLOG = 16384
DRAIN_BUDGET = 64


class Inlet:
    """The subscriptions and queryables; `dropped` counts the states not recorded, by reason."""

    def __init__(self, state: RunState, archive: Archive, outlet: Outlet, bus: Bus, options: SupervisorOptions) -> None:
        self.state = state
        self.archive = archive
        self.recorder = archive.recorder
        self.outlet = outlet
        self.bus = bus
        self.keys = state.keys
        step = options.max_seq_step if options.max_seq_step is not None else MAX_SEQ_STEP
        window_s = options.state_window_s or WINDOW_S
        self.intake = StateIntake(self.keys, state.scenario.size, max_seq_step=step, window_s=window_s)
        self.dropped = self.intake.dropped
        self.refusals = Refusals()
        self.watch = RunningFormation()  # realtime, before the run: a formation running already?
        self.states_in: Handoff[Sample] | None = None
        self._tasks: set[asyncio.Future[None]] = set()
        self.law_failed: set[int] = set()  # agents whose states said their law failed (once each)

    def declare(self, stack: contextlib.ExitStack, loop: asyncio.AbstractEventLoop) -> None:
        k, bus = self.keys, self.bus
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

    def flush_refusals(self, force: bool = False) -> None:
        """Held refusals out as events; the log backlog's overflow into `dropped`."""
        if self.states_in is not None and self.states_in.overflow:
            self.dropped["backlog"] = self.states_in.overflow  # states the supervisor could not keep up with
        for detail in self.refusals.due(self.state.local.now(), force):
            self.outlet.event("refused", [], **detail)

    # ---- states ----

    def _take(self, s: AgentState, payload: bytes) -> None:
        state = self.state
        if state.mode == "realtime" and not state.clock.ready and s.tick >= 0:
            self.watch.see(s, payload, state.local.now())  # a formation that runs already
            state.changed.set()
            return
        if state.mode == "lockstep":
            admitted = self.intake.admit(s, state.latest_allowed_t(), state.issued_k)
        else:
            admitted = self.intake.admit(s, state.mission_time() if state.clock.ready else None)
        if admitted:
            self.accept(s, payload)

    def _on_log(self, sample: Sample) -> None:
        """An agent's states since its last log, each taken as if it came on its state key."""
        try:
            msg: StateLog = _LOG.decode(sample.payload)
        except Dropped as exc:
            self.dropped[exc.reason] += 1
            return
        state = self.state
        if msg.agent != self.keys.agent_of(sample.key) or not 1 <= msg.agent <= state.scenario.size:
            self.dropped["unknown_sender"] += 1
            return
        if len(msg.states) > MAX_LOG_STATES:
            self.dropped["oversized"] += 1
            return
        agent, decode = msg.agent, self.intake.decode_from  # the sender is the log's: no key to parse per state
        if state.mode == "realtime" and not state.clock.ready:  # states before the run: each as _take does
            for payload in msg.states:
                if (s := decode(agent, payload)) is not None:
                    self._take(s, payload)
            return
        # The mission time once per log: lockstep's moves only when the run loop completes a tick,
        # realtime's by the microseconds this loop takes. Otherwise each state as _take, accept take it.
        now, allowed_t = state.mission_time(), state.latest_allowed_t()
        last_tick = state.issued_k if state.mode == "lockstep" else None
        admit, record = self.intake.admit, self._record
        taken = False
        for payload in msg.states:
            if (s := decode(agent, payload)) is not None and admit(s, allowed_t, last_tick):
                record(s, payload, now)
                taken = True
        if taken:
            state.changed.set()

    def accept(self, s: AgentState, payload: bytes) -> None:
        """Record an admitted state now."""
        self._record(s, payload, self.state.mission_time())
        self.state.changed.set()

    def _record(self, s: AgentState, payload: bytes, now: float) -> None:
        """Record an admitted state, heard at mission time `now` (the clock's, if it is ready)."""
        state, agent, tick = self.state, s.agent, s.tick
        if tick < 0 or state.mode == "lockstep":
            state.roster.report(agent, tick)  # tick < 0: hello, ready for tick 0
        if tick >= 0 and state.clock.ready:
            state.last_state_t[agent] = now
            state.last_state_made[agent] = s.t
            state.revision_of[agent] = s.ref_revision
            if state.roster.heard(agent):
                self.outlet.event("agent-resumed", [agent], t=min(s.t, now))
        if s.law_failed and agent not in self.law_failed:  # the robot is halted: the run is degraded
            self.law_failed.add(agent)
            self.outlet.event("law_failed", [agent], t=s.t, reason=s.law_failed)
        if (drops := self.recorder.receive(s)) is not None:
            self.outlet.event("messages-dropped", [agent], counts=drops)
        if self.archive.stream is not None:
            self.archive.stream.state(payload, s.t)

    # ---- liveliness, commands ----

    def _on_alive(self, sample: Sample) -> None:
        state = self.state
        agent = self.keys.agent_of(sample.key)
        if agent is None or not 1 <= agent <= state.scenario.size:
            return
        if sample.kind == "put":
            if state.roster.join(agent):
                self._new_epoch(agent)
                if state.clock.ready:  # rejoined during the run: silent only counting from now
                    state.last_state_t[agent] = state.last_state_made[agent] = state.mission_time()
                self.outlet.event("agent-joined", [agent])
        elif state.roster.leave(agent):
            self._new_epoch(agent)
            self.outlet.event("agent-left", [agent])
        state.changed.set()

    def _new_epoch(self, agent: int) -> None:
        self.intake.epoch(agent)
        self.recorder.new_epoch(agent)

    def _on_command(self, sample: Sample) -> None:
        forged = self.outlet.own.forged(sample.key, sample.payload)
        if forged is None:
            return
        reason, why = forged
        detail = self.refusals.note(reason, self.state.local.now(), why=why, key=sample.key)
        if detail is not None:
            log.warning("supervisor: refused a message on %s (%s, %s)", sample.key, reason, why)
            self.outlet.event("refused", [], **detail)

    # ---- queries ----

    def _on_reference_query(self, query: Query) -> None:
        msg = self.state.reference_message()
        msg.alive = sorted(self.state.alive)
        msg.resume = self.recorder.resume()
        query.reply(self.keys.reference, _encode(msg))

    def _on_perturb_query(self, query: Query) -> None:
        task = asyncio.ensure_future(self._perturb_on_demand(query))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    def _on_set_reference(self, query: Query) -> None:
        state = self.state
        try:
            state.scenario = retuned(state.scenario, query.payload, state.period_s, state.allowed)
        except Exception as exc:  # every refusal goes back to the asker
            query.reply_err(json.dumps({"ok": False, "error": str(exc)}).encode())
            return
        state.revision += 1
        self.recorder.retune(state.scenario)
        if self.archive.stream is not None:
            self.archive.stream.reference(state.revision, state.scenario.model_dump_json(), state.mission_time())
        self.outlet.reference()
        self.outlet.event("reference-changed", [], revision=state.revision)
        query.reply(self.keys.set_reference, json.dumps({"ok": True, "revision": state.revision}).encode())

    async def _perturb_on_demand(self, query: Query) -> None:
        try:
            msg: Perturb = _PERTURB.decode(query.payload)
            if msg.agent not in self.state.alive:
                ack = PerturbAck(agent=msg.agent, applied=False, error=f"agent {msg.agent} is not running")
            else:
                ack = await self.outlet.perturb(msg)
                if ack.applied:
                    self.outlet.event("perturbation", [msg.agent], t=ack.t, dx_m=msg.dx, dy_m=msg.dy, source="command")
        except Dropped as exc:
            ack = PerturbAck(agent=0, applied=False, error=f"bad perturbation request ({exc.reason})")
        query.reply(self.keys.perturb, _encode(ack))


__all__ = ["DRAIN_BUDGET", "LOG_BACKLOG", "Inlet"]
