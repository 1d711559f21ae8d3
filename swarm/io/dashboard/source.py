"""Feeds a FormationModel from a bus: the formation's states, reference, metrics, events, control.

One concurrency model: samples wait in bus inboxes (inside Zenoh, for a ZenohBus) and poll()
drains them into the model on the caller's loop, on a timer. Callbacks only file data: the
liveliness watcher appends to a deque, and the mission clock notes each Clock message when it
arrives (its estimate needs the arrival instant).
"""

from __future__ import annotations

import asyncio
import collections
import logging
from typing import Any

from swarm.io.dashboard.model import FormationModel
from swarm.runtime.bus import Bus, Handle, Inbox, Sample
from swarm.runtime.clock import MissionClock
from swarm.runtime.protocol.cadence import VIEW_BUDGET_HZ, view_stride
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import (
    AgentState,
    Clock,
    Control,
    Decoder,
    Dropped,
    Event,
    Metrics,
    Reference,
    encode,
)

log = logging.getLogger("swarm.io.dashboard")

WHO = "dashboard"
STATE_CAPACITY = 1 << 16  # states a poll may find waiting (a lockstep run at full speed, a slow write)
VIEW_CAPACITY = 1 << 13  # view states a poll may find waiting (~2000 a second: VIEW_BUDGET_HZ)


class BusSource:
    """Subscribes one formation on a bus; poll() hands what arrived to the model."""

    def __init__(
        self,
        bus: Bus,
        formation: str,
        model: FormationModel,
        clock: MissionClock | None = None,
        state_capacity: int = STATE_CAPACITY,
    ) -> None:
        self.bus = bus
        self.keys = Keys(formation)
        self.model = model
        self.clock = clock or MissionClock()
        self.state_capacity = state_capacity
        self.finished = False  # the supervisor said stop
        self.stop_reason = ""
        self.run_started = False  # the supervisor's run-started event came
        self.run_id = ""  # the run of the reference, when the supervisor names it
        self.dropped: collections.Counter[str] = collections.Counter()
        kinds = (AgentState, Reference, Metrics, Event, Control, Clock)
        self._dec: dict[Any, Decoder] = {k: Decoder(k) for k in kinds}
        self._alive: collections.deque[Sample] = collections.deque()
        self._supervisor_seen = False  # set from the watcher: announce again
        self._inboxes: dict[str, Inbox] = {}
        self._handles: list[Handle] = []
        self.stride = 1  # draw every state (1), or every n-th of each robot's, from its view key
        self.decimated = 0  # states not drawn: the ticks between a robot's view states

    # ---- lifetime ----

    def open(self) -> None:
        """Declare the inboxes and watchers, then announce Event(kind="ready") on the events key."""
        k, bus = self.keys, self.bus
        self._inboxes = {
            "reference": bus.inbox(k.reference, 64),
            "state": bus.inbox(k.all_states, self.state_capacity),
            "metrics": bus.inbox(k.metrics, 4096),
            "event": bus.inbox(k.events, 4096),
            "control": bus.inbox(k.control, 64),
        }
        self._handles = [
            bus.subscribe(k.clock, self._on_clock),
            bus.watch_alive(k.all_alive, self._alive.append),
            bus.watch_alive(k.supervisor_alive, self._on_supervisor),
        ]
        self.announce()

    def close(self) -> None:
        for h in [*self._inboxes.values(), *self._handles]:
            h.close()
        self._inboxes, self._handles = {}, []

    # ---- callbacks (any thread): file only ----

    def _on_clock(self, sample: Sample) -> None:
        try:
            self.clock.observe(self._dec[Clock].decode(sample.payload).t)
        except Dropped:
            pass

    def _on_supervisor(self, sample: Sample) -> None:
        if sample.kind == "put":
            self._supervisor_seen = True

    # ---- the loop's side ----

    def announce(self) -> None:
        """Tell the launcher this dashboard is subscribed (it waits for this before the run starts)."""
        t = self.clock.now() if self.clock.ready else 0.0
        self.bus.put(self.keys.events, encode(Event(t=t, kind="ready", detail={"who": WHO})))

    @property
    def waiting(self) -> bool:
        """Nothing has come from a run yet: keep announcing (a first announcement may go unheard)."""
        return not (self.run_started or self.finished or self.model.states)

    def poll(self) -> int:
        """Drain every inbox into the model; the number of samples taken."""
        if self._supervisor_seen:
            self._supervisor_seen = False
            self.announce()
        n = 0
        while self._alive:
            s = self._alive.popleft()
            agent = self.keys.agent_of(s.key)
            if agent is not None:
                self.model.on_alive(agent, s.kind == "put")
            n += 1
        if not self._inboxes:
            return n
        for s in self._inboxes["reference"].drain():
            self.on_reference(s.payload)
            n += 1
        if self.stride == 1:
            drained = self._inboxes["state"].drain()
            for s in drained:
                self._state(s)
        else:
            drained = self._inboxes["view"].drain()
            for s in drained:
                self._view(s)
            if not self.model.large:  # (a large formation is coordinated at each take)
                self.model.coordinate()
        n += len(drained)
        for kind, handle in (
            ("metrics", self._metrics),
            ("event", self._event),
            ("control", self._control),
        ):
            samples = self._inboxes[kind].drain()
            for s in samples:
                handle(s)
            n += len(samples)
        return n

    def _choose_intake(self) -> None:
        """After a reference: every state from the state keys, or (past VIEW_BUDGET_HZ states a
        second, swarm/runtime/node/robots.py) every n-th state of each robot from its view key. The
        subscription changes with it: a thousand robots' states at 20 Hz kept this process, and the
        hosts sending them, short of CPU."""
        m = self.model
        assert m.scenario is not None
        stride = view_stride(m.scenario.size, m.period_s, m.mode)
        if stride == self.stride or not self._inboxes:
            self.stride = stride
            return
        k, bus, was = self.keys, self.bus, self.stride
        self.stride = stride
        if was == 1:
            self._inboxes.pop("state").close()
            self._inboxes["view"] = bus.inbox(k.all_views, VIEW_CAPACITY)
        elif stride == 1:
            self._inboxes.pop("view").close()
            self._inboxes["state"] = bus.inbox(k.all_states, self.state_capacity)
        if stride > 1:
            text = (
                f"dashboard: {m.scenario.size} robots at {1 / m.period_s:g} Hz: drawn from their view keys, "
                f"1 state in {stride} (decimating to {VIEW_BUDGET_HZ:g} states/s at most)"
            )
            log.warning("%s", text)
            self.model.note(text, "WARN")

    def _decode(self, cls: type, payload: bytes) -> Any:
        try:
            return self._dec[cls].decode(payload)
        except Dropped as exc:
            self.dropped[exc.reason] += 1
            return None

    def on_reference(self, payload: bytes) -> None:
        msg = self._decode(Reference, payload)
        if msg is None:
            return
        try:
            self.model.on_reference(msg)
        except ValueError as exc:
            self.dropped["invalid_reference"] += 1
            log.warning("dashboard: reference revision %s not usable: %s", msg.revision, exc)
            return
        self.run_id = getattr(msg, "run", "") or self.run_id  # (Reference.run: messages of newer supervisors)
        self._choose_intake()

    def _sender_state(self, s: Sample) -> AgentState | None:
        """The state in a sample, if it decodes and its sender is the agent of its key."""
        msg = self._decode(AgentState, s.payload)
        if msg is not None and self.keys.agent_of(s.key) != msg.agent:
            self.dropped["wrong_sender"] += 1
            return None
        return msg

    def _state(self, s: Sample) -> None:
        msg = self._sender_state(s)
        if msg is not None:
            self.model.on_state(msg, coordinate=not self.model.large)

    def _view(self, s: Sample) -> None:
        """One robot's view state: drawn if newer than its latest; the ticks in between are counted
        as decimated (not sent to observers, or lost)."""
        state = self._sender_state(s)
        if state is None:
            return
        last = self.model.latest.get(state.agent)
        if last is not None and state.tick <= last.tick:
            return  # drawn from the state keys before the switch
        if self.model.on_state(state, coordinate=False) and last is not None:
            self.decimated += state.tick - last.tick - 1

    def _metrics(self, s: Sample) -> None:
        msg = self._decode(Metrics, s.payload)
        if msg is not None:
            self.model.on_metrics(msg)

    def _event(self, s: Sample) -> None:
        ev = self._decode(Event, s.payload)
        if ev is None or (ev.kind == "ready" and ev.detail.get("who") == WHO):
            return  # our own announcements are not part of the run
        if ev.kind == "run-started":
            self.run_started = True
        self.model.on_event(ev)

    def _control(self, s: Sample) -> None:
        msg = self._decode(Control, s.payload)
        if msg is None or msg.command != "stop":
            return
        run = getattr(msg, "run", "")
        if run and self.run_id and run != self.run_id:
            self.dropped["other_run"] += 1  # another run's supervisor stopping: not ours
            return
        self.finished, self.stop_reason = True, msg.reason

    async def fetch_reference(self, every_s: float = 0.5, timeout_s: float = 1.0) -> None:
        """Ask the supervisor for the current reference until one is known (it may start later)."""
        while self.model.scenario is None:
            for reply in await self.bus.request(self.keys.reference, timeout_s=timeout_s):
                if reply.ok and self.model.scenario is None:
                    self.on_reference(reply.payload)
            if self.model.scenario is None:
                await asyncio.sleep(every_s)
