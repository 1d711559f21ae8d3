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
import math
import time
from typing import Any

from swarm.io.dashboard.model import FormationModel
from swarm.runtime.bus import Bus, Handle, Inbox, Sample
from swarm.runtime.clock import MissionClock
from swarm.runtime.keys import Keys
from swarm.runtime.messages import AgentState, Clock, Control, Decoder, Dropped, Event, Metrics, Reference, encode

log = logging.getLogger("swarm.io.dashboard")

WHO = "dashboard"
STATE_CAPACITY = 1 << 16  # states a poll may find waiting (a lockstep run at full speed, a slow write)
#: Realtime states drawn per second at most: past it each robot is drawn at most every
#: robots / STATE_BUDGET_HZ seconds (a thousand robots at 20 Hz: every 0.2 s), said in the log.
STATE_BUDGET_HZ = 5000.0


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
        self._dec: dict[Any, Decoder] = {k: Decoder(k) for k in (AgentState, Reference, Metrics, Event, Control, Clock)}
        self._alive: collections.deque[Sample] = collections.deque()
        self._supervisor_seen = False  # set from the watcher: announce again
        self._inboxes: dict[str, Inbox] = {}
        self._handles: list[Handle] = []
        self._taken_at: dict[str, float] = {}  # state key -> when its last state was drawn
        self.decimated = 0  # states not drawn (the budget above)
        self.now = time.monotonic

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
        drained = self._inboxes["state"].drain()
        for s in self._decimate(drained):
            self._state(s)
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

    def _decimate(self, samples: list[Sample]) -> list[Sample]:
        """Realtime, past STATE_BUDGET_HZ: each robot's newest state at most every robots / budget s."""
        if not samples or self.model.mode == "lockstep":
            return samples
        now = self.now()
        for s in samples:
            self._taken_at.setdefault(s.key, -math.inf)
        every = len(self._taken_at) / STATE_BUDGET_HZ
        if every <= self.model.period_s:
            return samples
        newest: dict[str, Sample] = {s.key: s for s in samples}
        keep = [s for key, s in newest.items() if now - self._taken_at[key] >= every]
        for s in keep:
            self._taken_at[s.key] = now
        if not self.decimated and len(keep) < len(samples):
            text = (
                f"dashboard: {len(self._taken_at)} robots: each drawn at most every {every:.2g} s "
                f"(decimating to {STATE_BUDGET_HZ:g} states/s)"
            )
            log.warning("%s", text)
            self.model.note(text, "WARN")
        self.decimated += len(samples) - len(keep)
        return keep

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

    def _state(self, s: Sample) -> None:
        msg = self._decode(AgentState, s.payload)
        if msg is None:
            return
        if self.keys.agent_of(s.key) != msg.agent:
            self.dropped["wrong_sender"] += 1
            return
        self.model.on_state(msg)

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
