"""The lockstep run: windows of ticks granted ahead of the slowest agent, ticks recorded as the
agents' logs complete them (swarm.runtime.supervisor.mission for the plan). A tick that cannot
complete within the tick timeout goes on without the silent agents (they count as lost); with
nobody left the run aborts.
"""

from __future__ import annotations

import functools
import logging

from swarm.runtime.supervisor.archive import Archive
from swarm.runtime.supervisor.inlet import Inlet
from swarm.runtime.supervisor.outlet import Outlet
from swarm.runtime.supervisor.state import METRICS_HZ, RunState, SupervisorError, SupervisorOptions

log = logging.getLogger("swarm.supervisor")


class LockstepRun:
    """The lockstep run loop (tick_timeout_s, window_ticks: SupervisorOptions)."""

    def __init__(
        self, state: RunState, archive: Archive, outlet: Outlet, inlet: Inlet, options: SupervisorOptions
    ) -> None:
        self.state, self.archive, self.outlet, self.inlet = state, archive, outlet, inlet
        timeout = options.tick_timeout_s
        self.tick_timeout_s = timeout if timeout is not None else max(2.0, 100 * state.period_s)
        self.window_ticks = options.window_ticks

    async def run(self) -> None:
        """Grant windows of ticks ahead of the slowest agent; record ticks as the logs complete them."""
        state, outlet, recorder = self.state, self.outlet, self.archive.recorder
        state.clock.set_origin(0.0)
        state.roster.start()
        self.archive.start(outlet.stream_failed)
        outlet.event("run-started", sorted(state.alive), t=0.0, mode=state.mode, run=state.run_id)
        every = state.mission.metrics_every(METRICS_HZ)
        last = state.mission.lockstep_ticks[-1]
        now = state.local.now
        slowest = 0.0  # the longest one tick took to complete so far
        while state.done_k < last:
            if state.stop.is_set():
                return
            if self._window_low():
                self._grant(state.issued_k + 1)
            k = state.done_k + 1
            began = now()
            timeout = max(self.tick_timeout_s, 10 * slowest)  # a slow formation is not a stuck one
            if await state.wait_for(functools.partial(self._progress, k), timeout):
                slowest = max(slowest, now() - began)
            else:
                self._tick_timed_out(k, k * state.period_s, timeout)
            while state.done_k < last and state.roster.tick_complete(state.done_k + 1):
                state.done_k += 1
                k = state.done_k
                if k >= 1:
                    outlet.edge_events(recorder.complete(k - 1))
                    if (k - 1) % every == 0:
                        outlet.metrics(k - 1, self.inlet.dropped)
            state.roster.forget(state.done_k - 2)
            if not state.alive:
                raise SupervisorError("every agent has left the formation")
        state.ran_to_end = True

    def _window_low(self) -> bool:
        """Ticks are left to grant, and at most half a window is granted beyond the last complete."""
        state = self.state
        last = state.mission.lockstep_ticks[-1]
        return state.issued_k < last and state.issued_k - state.done_k <= self.window_ticks // 2

    def _progress(self, k: int) -> bool:
        """Tick k is complete, or the window needs topping up."""
        return self.state.roster.tick_complete(k) or self._window_low()

    def _grant(self, k: int) -> None:
        state = self.state
        tick = state.mission.window(k, self.window_ticks, state.revision, state.run_id)
        tick.alive = sorted(state.roster.waiting)
        state.issued_k = tick.final
        self.outlet.tick(tick)
        due = [(k, a, dx, dy) for a, dx, dy in tick.perturbations] + list(tick.later)
        for j, agent, dx, dy in due:
            self.outlet.event("perturbation", [agent], t=j * state.period_s, dx_m=dx, dy_m=dy, source="schedule")

    def _tick_timed_out(self, k: int, t: float, timeout: float) -> None:
        state = self.state
        if state.stop.is_set():
            return
        silent = state.roster.stuck(k)
        state.roster.drop_silent(silent)
        log.warning(
            "supervisor: tick %d not reported by agents %s within %g s: no longer waited for", k, silent, timeout
        )
        for a in silent:
            self.outlet.event("agent-dropped", [a], t=t, reason="silent", tick=k, timeout_s=timeout)
        if not state.roster.waiting:
            raise SupervisorError(f"no agent reported tick {k} within {timeout:g} s (silent: {silent}): the run stops")


__all__ = ["LockstepRun"]
