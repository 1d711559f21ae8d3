"""The realtime run: the mission clock out at CLOCK_HZ, scheduled perturbations sent ahead of time,
ticks marked complete as the agents' logs come (or a second late), until duration + 2 periods; or,
adopted, the same from the running formation's mission time on.

A live agent silent for silence_s is lost until its states come back (check_silence, every flush);
with no live agent at all for max(EMPTY_S, silence_s) the run aborts. A run adopted past its
mission's end stops the agents and says "aborted", since nobody supervised the end.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable

from swarm.runtime.protocol.cadence import realtime_log_interval
from swarm.runtime.supervisor.archive import Archive
from swarm.runtime.supervisor.inlet import Inlet
from swarm.runtime.supervisor.outlet import Outlet
from swarm.runtime.supervisor.state import CLOCK_HZ, METRICS_HZ, RunState, SupervisorError, SupervisorOptions

log = logging.getLogger("swarm.supervisor")

#: At the mission's end, wait at most this long past the log interval for the agents' last logs
#: (they come every swarm.runtime.protocol.cadence.realtime_log_interval).
TAIL_WAIT_S = 1.0
#: With no live agent at all for this long the run is aborted.
EMPTY_S = 10.0


class RealtimeRun:
    """The realtime run loop, fresh or adopted (silence_s: SupervisorOptions)."""

    def __init__(
        self, state: RunState, archive: Archive, outlet: Outlet, inlet: Inlet, options: SupervisorOptions
    ) -> None:
        self.state, self.archive, self.outlet, self.inlet = state, archive, outlet, inlet
        self.recorder = archive.recorder
        self.silence_s = options.silence_s if options.silence_s is not None else max(2.0, 100 * state.period_s)

    async def run(self, adopt: bool) -> None:
        state = self.state
        if adopt:
            self._adopt()
            t = state.mission_time()
            if state.mission.over(t):  # nobody supervised the mission's end: not "completed"
                # The agents take Control(stop) only from the run whose reference they hold: let them
                # adopt this one first (a period or so), else they would wait out their orphan timeout.
                await state.wait_for(self._reference_taken, max(1.0, 10 * state.period_s))
                raise SupervisorError(
                    f"formation {state.keys.formation!r} adopted at mission time {t:.3f} s, past the end of its"
                    f" mission ({state.scenario.duration_s:g} s): its end was not supervised; the agents are stopped"
                )
        else:
            self.inlet.watch.held.clear()
            state.clock.set_origin(0.0)
            state.roster.start()
            self.archive.start(self.outlet.stream_failed)
            self.outlet.event("run-started", sorted(state.alive), t=0.0, mode=state.mode, run=state.run_id)
        state.run_start_t = state.mission_time()
        tasks = [asyncio.ensure_future(self._clock_task()), asyncio.ensure_future(self._scheduled_perturbations())]
        try:
            await self._mission()
        finally:
            state.stop.set()
            for task in tasks:
                task.cancel()

    async def _mission(self) -> None:
        """Until the mission's end: complete ticks, publish metrics, abort if nobody is left."""
        state, recorder, outlet = self.state, self.recorder, self.outlet
        empty_since: float | None = None
        while not state.stop.is_set():
            t = state.mission_time()
            if state.mission.over(t):
                state.ran_to_end = True
                # The agents' logs trail their states by up to LOG_REALTIME_S: take the last ones in.
                last = recorder.steps - 1
                await state.wait_for(self._recorded_to(last), TAIL_WAIT_S + realtime_log_interval(state.scenario.size))
                break
            k_done = state.mission.completed_up_to((recorder.last_input_tick[a - 1] for a in state.alive), t)
            if k_done is not None:
                outlet.edge_events(recorder.complete(k_done))
                outlet.metrics(k_done, self.inlet.dropped)
            empty_since = None if state.alive else (t if empty_since is None else empty_since)
            # A network outage (a router restart) takes every token at once: give them time to come back.
            if empty_since is not None and t - empty_since > max(EMPTY_S, self.silence_s):
                raise SupervisorError(
                    f"every agent has left the formation (none for {max(EMPTY_S, self.silence_s):g} s)"
                )
            await state.sleep(1.0 / METRICS_HZ)
        outlet.edge_events(recorder.complete(recorder.steps - 1))

    async def _clock_task(self) -> None:
        seq = 0
        while not self.state.stop.is_set():
            seq += 1
            self.outlet.clock(seq)
            await self.state.sleep(1.0 / CLOCK_HZ)

    async def _scheduled_perturbations(self) -> None:
        state = self.state
        for planned in state.mission.perturbation_plan(state.adopted_at_t):
            if await state.sleep(planned.send_at - state.mission_time()):
                return
            p = planned.request
            ack = await self.outlet.perturb(p)
            if ack.applied:
                self.outlet.event("perturbation", [p.agent], t=ack.t, dx_m=p.dx, dy_m=p.dy, source="schedule")
            else:
                log.warning("supervisor: scheduled perturbation of agent %d failed: %s", p.agent, ack.error)

    def _adopt(self) -> None:
        """Take over a running formation: its mission time, a higher revision, a new segment."""
        state, watch, outlet = self.state, self.inlet.watch, self.outlet
        running = watch.running(state.alive)
        state.clock.set_origin(state.local.now() + watch.mission_offset(running))
        t = state.adopted_at_t = state.mission_time()
        state.revision = max(state.revision, watch.revision) + 1
        for ev in self.recorder.events:  # heard while deciding: at the adoption, on the run's time
            ev["t"] = t
        state.roster.start()
        self.archive.start(outlet.stream_failed)
        outlet.reference()
        absent = sorted(state.roster.everyone - state.alive)
        segment = self.archive.segments
        outlet.event(
            "supervisor-adopted", sorted(state.alive), t=t, run=state.run_id, revision=state.revision, absent=absent,
            segment=segment,
        )  # fmt: skip
        log.info(
            "supervisor: adopted formation %r at mission time %.3f s (agents %s, revision %d, segment %d)",
            state.keys.formation, t, sorted(state.alive), state.revision, segment,
        )  # fmt: skip
        held = sorted((item for q in watch.held.values() for item in q), key=lambda item: item[0].t)
        watch.held.clear()
        for s, payload in held:
            if self.inlet.intake.admit(s, t):
                self.inlet.accept(s, payload)

    def _reference_taken(self) -> bool:
        """Every live agent has published a state under this supervisor's reference."""
        return all(self.state.revision_of.get(a, 0) >= self.state.revision for a in self.state.alive)

    def _recorded_to(self, k: int) -> Callable[[], bool]:
        """Every live agent's input of tick k is recorded."""
        return lambda: all(self.recorder.last_input_tick[a - 1] >= k for a in self.state.alive)

    def check_silence(self) -> None:
        """Live agents with no state for silence_s are lost (until heard again)."""
        state = self.state
        if state.run_start_t is None or state.stop.is_set():
            return
        t, start_t = state.mission_time(), state.run_start_t
        for a in sorted(state.alive - state.roster.silent):
            last = max(state.last_state_t.get(a, start_t), start_t)
            if t - last > self.silence_s:
                state.roster.drop_silent([a])
                log.warning("supervisor: no state from agent %d for %.3g s: lost until it is heard again", a, t - last)
                left = max(state.last_state_made.get(a, start_t), start_t)  # (silence counts arrivals)
                self.outlet.event("agent-dropped", [a], t=left, reason="silent", silence_s=self.silence_s)


__all__ = ["EMPTY_S", "TAIL_WAIT_S", "RealtimeRun"]
