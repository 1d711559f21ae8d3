"""The supervisor: the formation's virtual centre, mission clock, perturbations and recorder.

It publishes the reference (the scenario: trajectory, shape, law, gains; versioned; with a run id
that its Ticks, Clock and Control carry) and answers late joiners' queries for it, with each
robot's last recorded pose to resume from; drives ticks (lockstep) or the mission clock (realtime)
to the plan of swarm.runtime.supervisor.mission; injects scheduled and on-demand perturbations; takes agent
states through a trust boundary (swarm.runtime.protocol.intake) into the Recorder and the stream on disk
(swarm.runtime.recording.stream); refuses Ticks, Clocks and Controls it did not send; and says honestly how
the run ended (swarm.runtime.recording.outcome). It talks only through a Bus (Zenoh, or in memory in tests).

Composed of: RunState (state.py: what the run is, its clocks and waits), Archive (archive.py: the
recorder and the stream), Outlet and Inlet (outlet.py, inlet.py: what it puts, what it takes in),
and the run loop: LockstepRun (lockstep.py) or RealtimeRun (realtime.py), driven from here (join
or adopt, housekeeping, the end). Every wait goes through options.clock (a LocalClock).

Faults it handles: a lockstep tick that cannot complete times out (the silent agents are no longer
waited for and count as lost; nobody left: aborted); a realtime agent silent for silence_s is lost
until its states come back; an agent that restarts (its token goes and comes back) is back, with a
new sequence epoch; a realtime supervisor started while the formation runs adopts it (the stretch
nobody recorded is runtime["unsupervised"]; one started past the mission's end stops the agents
and says "aborted", since nobody supervised the end).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from pathlib import Path
from typing import Any

from swarm.runtime import heap
from swarm.runtime.bus import Bus
from swarm.runtime.recording.outcome import exit_code
from swarm.runtime.recording.recorder import NotWritten, Recorder
from swarm.runtime.supervisor.archive import Archive
from swarm.runtime.supervisor.inlet import Inlet
from swarm.runtime.supervisor.lockstep import LockstepRun
from swarm.runtime.supervisor.mission import Mission
from swarm.runtime.supervisor.outlet import Outlet, on_loop, request_perturbation
from swarm.runtime.supervisor.realtime import RealtimeRun
from swarm.runtime.supervisor.state import RunState, SupervisorError, SupervisorOptions
from swarm.scenario import Scenario

log = logging.getLogger("swarm.supervisor")

#: Adoption: once one running agent is heard, wait at most this long to hear the others.
GATHER_S = 0.5


class Supervisor:
    """One run of a formation's supervisor: Supervisor(scenario, mode, bus, out_dir, options).run()."""

    def __init__(
        self, scenario: Scenario, mode: str, bus: Bus, out_dir: Path, options: SupervisorOptions | None = None
    ) -> None:
        self.options = options = options or SupervisorOptions()
        self.state = RunState(scenario, mode, options)
        self.archive = Archive(self.state, out_dir)
        self.outlet = Outlet(self.state, self.archive, bus)
        self.inlet = Inlet(self.state, self.archive, self.outlet, bus, options)
        self.lockstep = LockstepRun(self.state, self.archive, self.outlet, self.inlet, options)
        self.realtime = RealtimeRun(self.state, self.archive, self.outlet, self.inlet, options)
        self.adopt_window_s = options.adopt_window_s if mode == "realtime" else 0.0

    # ---- what callers read ----

    @property
    def scenario(self) -> Scenario:
        return self.state.scenario

    @property
    def mode(self) -> str:
        return self.state.mode

    @property
    def run_id(self) -> str:
        return self.state.run_id

    @property
    def mission(self) -> Mission:
        return self.state.mission

    @property
    def recorder(self) -> Recorder:
        return self.archive.recorder

    @property
    def stop(self) -> asyncio.Event:
        return self.state.stop

    @property
    def t0(self) -> float | None:
        """The local instant of mission time 0; None before the run started or was adopted."""
        return self.state.t0

    def mission_time(self) -> float:
        return self.state.mission_time()

    def interrupt(self) -> None:
        """Ctrl-C / SIGTERM: stop now; the recording is still written."""
        self.state.interrupt()

    # ---- the run ----

    async def run(self) -> dict[str, Any]:
        """Declare, wait for every agent (or adopt a running formation), run the mission, stop the
        agents, write the results. Raises SupervisorError (with .summary) if the run aborted."""
        state, outlet = self.state, self.outlet
        failure: BaseException | None = None
        with contextlib.ExitStack() as stack:
            outlet.declare(stack)
            self.inlet.declare(stack, asyncio.get_running_loop())
            stack.callback(setattr, outlet, "closed", True)  # first thing on the way out: late callbacks put nothing
            house = asyncio.ensure_future(self._housekeeping())
            stack.callback(house.cancel)
            try:
                outlet.event("ready", [], who="supervisor", formation=state.keys.formation, mode=state.mode)
                outlet.reference()
                adopt = await self._join_or_adopt()
                if not state.stop.is_set():
                    heap.settle()
                    how = "adopted: the" if adopt else f"all {state.scenario.size} agents ready;"
                    log.info("supervisor: %s %s run starts", how, state.mode)
                    await (self.lockstep.run() if state.mode == "lockstep" else self.realtime.run(adopt))
            except BaseException as exc:  # the results are written whatever happened
                failure = exc
                if not isinstance(exc, Exception):  # cancelled, KeyboardInterrupt, SystemExit
                    state.requested = "interrupted"
                else:
                    state.requested, state.error = "aborted", str(exc) or type(exc).__name__
            summary = self._finish()
        if isinstance(failure, SupervisorError):
            failure.summary = summary
        if failure is not None:
            raise failure
        return summary

    async def _join_or_adopt(self) -> bool:
        """Wait for every agent's hello; True instead if a running formation is to be adopted."""
        state, watch, roster = self.state, self.inlet.watch, self.state.roster
        log.info("supervisor: waiting for agents %s of formation %r", roster.missing, state.keys.formation)
        started = state.local.now()
        if self.adopt_window_s > 0:

            def either() -> bool:
                return not roster.missing or bool(watch.running(state.alive))

            await state.wait_for(either, self.adopt_window_s)
            if watch.running(state.alive) and not state.stop.is_set():
                await state.wait_for(lambda: watch.running(state.alive) == sorted(state.alive), GATHER_S)
                return True
        join_timeout_s = self.options.join_timeout_s
        remaining = join_timeout_s - (state.local.now() - started)
        ok = await state.wait_for(lambda: not roster.missing, remaining)
        if not ok and not state.stop.is_set():
            raise SupervisorError(
                f"agents {roster.missing} did not join formation {state.keys.formation!r} within {join_timeout_s:g} s"
            )
        return False

    async def _housekeeping(self) -> None:
        """Every flush_s: held refusals out, the stream to disk; realtime, agents gone silent."""
        local, flush_s = self.state.local, self.options.flush_s
        while True:
            await local.sleep_until(local.now() + flush_s)
            self._flush()
            if self.state.mode == "realtime":
                self.realtime.check_silence()

    def _flush(self, force: bool = False) -> None:
        self.inlet.flush_refusals(force)
        self.archive.flush(self.inlet.dropped, self.inlet.refusals.counts)

    def _finish(self) -> dict[str, Any]:
        """Stop the agents, close the stream with the outcome, write the results (a full disk: one
        line and an event saying what was kept; never a traceback)."""
        state, archive, outlet = self.state, self.archive, self.outlet
        self._flush(force=True)
        t = state.mission_time()
        stopped, lost = archive.outcome(t)
        outlet.stop_agents(stopped)
        stop_ev: dict[str, Any] = {"t": t, "kind": "stopped", "agents": [], "reason": stopped}
        if state.error:
            stop_ev["error"] = state.error
        archive.close(stop_ev)
        try:
            summary = archive.write(stopped, lost, self.inlet.dropped, self.inlet.refusals.counts)
        except NotWritten as exc:
            summary = exc.summary
            kept = archive.kept()
            message = f"cannot write the results into {archive.out_dir}: {exc.cause}; kept {kept}"
            log.error("supervisor: %s", message)
            summary["runtime"]["write_error"] = message
            outlet.event("disk-error", [], what="results", error=str(exc.cause), kept=kept)
        # Published once the results are on disk: whoever waits for "stopped" may read them.
        outlet.stopped(t, stopped)
        return summary


__all__ = [
    "Supervisor",
    "SupervisorError",
    "SupervisorOptions",
    "exit_code",
    "on_loop",
    "request_perturbation",
]
