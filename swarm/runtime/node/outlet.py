"""States out: each robot's AgentState of the tick on its own key (or its cell's), every n-th also
on its view key (view_stride), and in StateLogs to the supervisor (off the critical path).

    LastAct + observation + health -> tick_states (states.py) -> encode -> state, view, log publishers
"""

from __future__ import annotations

from collections.abc import Callable

from swarm.core.step import Observation
from swarm.runtime.bus import Bus
from swarm.runtime.clock import MissionClock
from swarm.runtime.node.fleet import Fleet
from swarm.runtime.node.health import Health
from swarm.runtime.node.states import StateHeader, tick_states
from swarm.runtime.node.wiring import Wiring
from swarm.runtime.protocol.admission import Inbound
from swarm.runtime.protocol.cadence import LOG_S, LOG_TICKS, lockstep_log_interval, realtime_log_interval
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import StateLog, encode


class Outlet:
    def __init__(
        self,
        bus: Bus,
        keys: Keys,
        fleet: Fleet,
        wiring: Wiring,
        health: Health,
        mission: MissionClock,
        inbound: Inbound,
    ) -> None:
        self.bus, self.keys, self.fleet, self.wiring = bus, keys, fleet, wiring
        self.health, self.mission, self.inbound = health, mission, inbound
        self.ids = fleet.ids
        self.seq = 0
        self.misses: Callable[[], int] = lambda: 0  # the realtime driver's deadline misses
        self._logs: list[list[bytes]] = [[] for _ in self.ids]
        self._logged_at = 0.0
        self._log_every_s = LOG_S
        self._now: Callable[[], float] = lambda: 0.0

    def declared(self, now: Callable[[], float]) -> None:
        """The publishers are declared: logs go out every LOG_S (lockstep) or realtime_log_interval."""
        size = self.fleet.view.size
        lockstep = self.fleet.view.mode == "lockstep"
        self._log_every_s = lockstep_log_interval(size) if lockstep else realtime_log_interval(size)
        self._now = now

    def publish(self, k: int, t: float, obs: Observation, stage: int = 0) -> None:
        """Each robot's tick-k state; stage 1: the second exchange's (with e_i'), not logged."""
        fleet, wiring, h = self.fleet, self.wiring, self.health
        figures = h.figures(self.mission.local_now())
        sent_at = self.mission.now() if self.mission.ready else 0.0
        view = fleet.view
        cells = wiring.own_cells(obs.q) if view.cell_m is not None else None
        if cells is not None and stage == 0:
            wiring.follow_cells(cells)
        pubs, logs, log = wiring.states, self._logs, bool(wiring.logs) and stage == 0
        due = wiring.view_due
        viewed = due[k % len(due)] if due and stage == 0 and k >= 0 else frozenset()
        header = StateHeader(
            self.seq,
            view.revision,
            view.mode,
            h.loop_period_s,
            self.misses(),
            dict(self.inbound.dropped),
            h.degree_exceeded,
            figures,
            sent_at,
        )
        for b, msg in enumerate(tick_states(header, fleet.last, k, t, obs, cells, stage)):
            payload = encode(msg)
            if log:
                logs[b].append(payload)
            if b in viewed:
                wiring.views[b].put(payload)
            if cells is None:
                pubs[b].put(payload)
            else:
                pubs[b].put(payload, cells[b])
        self.seq += len(self.ids)

    def hello(self) -> None:
        """State at tick -1: ready for tick 0. Its log goes out with a blocking put, not on the
        realtime log publisher just declared (which drops rather than wait): the supervisor waits
        for every hello, and through those publishers a host's last robots' hellos, sent in one
        burst with the others, were lost in 2 of 10 launches of 500 robots in 2 hosts."""
        self.publish(-1, 0.0, self.fleet.observe(0.0))
        self.flush_log(block=True)

    def flush_log(self, due_only: bool = False, block: bool = False) -> None:
        """Send each robot's states since its last log to the supervisor (due_only: only if LOG_TICKS
        states are waiting or LOG_S (lockstep) / realtime_log_interval (realtime) has passed;
        block: wait for room in the send queue, whatever the publishers do)."""
        if not self.wiring.logs or not self._logs[0]:
            return
        now = self._now()
        if due_only and len(self._logs[0]) < LOG_TICKS and now - self._logged_at < self._log_every_s:
            return
        self._logged_at = now
        for b, i in enumerate(self.ids):
            payload = encode(StateLog(agent=i, states=self._logs[b]))
            if block:
                self.bus.put(self.keys.log(i), payload, block=True)
            else:
                self.wiring.logs[b].put(payload)
            self._logs[b] = []
