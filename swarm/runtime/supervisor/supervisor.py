"""The supervisor: the formation's virtual centre, mission clock, perturbations and recorder.

It publishes the reference (the scenario: trajectory, shape, law, gains; versioned; with a run id
that its Ticks, Clock and Control carry) and answers late joiners' queries for it, with each
robot's last recorded pose to resume from; drives ticks (lockstep) or the mission clock (realtime)
to the plan of swarm.runtime.supervisor.mission; injects scheduled and on-demand perturbations; takes agent
states through a trust boundary (swarm.runtime.protocol.intake) into the Recorder and the stream on disk
(swarm.runtime.recording.stream); refuses Ticks, Clocks and Controls it did not send; and says honestly how
the run ended (swarm.runtime.recording.outcome). It talks only through a Bus (Zenoh, or in memory in tests).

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
import functools
import logging
import secrets
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from swarm.runtime import heap
from swarm.runtime.bus import Bus
from swarm.runtime.protocol.cadence import MAX_WINDOW, realtime_log_interval
from swarm.runtime.protocol.messages import Clock
from swarm.runtime.recording.outcome import exit_code
from swarm.runtime.recording.stream import FLUSH_S
from swarm.runtime.supervisor.supervisor_bus import CLOCK_HZ, METRICS_HZ, SupervisorError, on_loop, request_perturbation
from swarm.runtime.supervisor.supervisor_disk import SupervisorDisk
from swarm.scenario import Scenario
from swarm.scenario.conditions import Violation

log = logging.getLogger("swarm.supervisor")

#: Realtime: watch this long for a formation already running before waiting for hellos.
ADOPT_WINDOW_S = 2.0
#: Adoption: once one running agent is heard, wait at most this long to hear the others.
GATHER_S = 0.5


#: Realtime: at the mission's end, wait at most this long past the log interval for the agents'
#: last logs (they come every swarm.runtime.protocol.cadence.realtime_log_interval).
TAIL_WAIT_S = 1.0

#: Lockstep: ticks granted per Tick message (swarm.runtime.protocol.messages.Tick).
WINDOW_TICKS = 256

#: Realtime: with no live agent at all for this long the run is aborted.
EMPTY_S = 10.0


class Supervisor(SupervisorDisk):
    """Knobs:
    tick_timeout_s   lockstep: a tick waits this long for its reports (default max(2 s, 100 periods),
                     and at least 10 times the slowest tick so far), then goes on without the silent
    silence_s        realtime: a live agent with no state for this long is lost until heard again
                     (default max(2 s, 100 periods))
    adopt_window_s   realtime: watch this long for a running formation to adopt (0: never)
    window_ticks     lockstep: ticks granted per Tick (the agents run through them by themselves;
                     the next window goes out when half of this one is complete)
    flush_s          the stream's flush interval (swarm.runtime.recording.stream)
    max_seq_step, state_window_s   the state intake's bounds (swarm.runtime.protocol.intake: 10^6, 2 s)
    run_id           default: 16 random hex digits
    """

    def __init__(
        self,
        scenario: Scenario,
        mode: str,
        bus: Bus,
        out_dir: Path,
        *,
        period_s: float | None = None,
        violations: list[Violation] | None = None,
        join_timeout_s: float = 60.0,
        allowed: tuple[str, ...] = (),
        monotonic: Callable[[], float] = time.monotonic,
        tick_timeout_s: float | None = None,
        silence_s: float | None = None,
        adopt_window_s: float = ADOPT_WINDOW_S,
        flush_s: float = FLUSH_S,
        window_ticks: int = WINDOW_TICKS,
        max_seq_step: int | None = None,
        state_window_s: float | None = None,
        run_id: str | None = None,
    ) -> None:
        super().__init__(
            scenario,
            mode,
            bus,
            out_dir,
            period_s,
            monotonic,
            run_id or secrets.token_hex(8),
            max_seq_step,
            state_window_s,
        )
        self.violations = violations or []
        self.join_timeout_s = join_timeout_s
        self.allowed = allowed
        self.tick_timeout_s = tick_timeout_s if tick_timeout_s is not None else max(2.0, 100 * self.period_s)
        if not 1 <= window_ticks <= MAX_WINDOW:
            raise ValueError(f"window_ticks must be 1 .. {MAX_WINDOW}, not {window_ticks}")
        self.window_ticks = window_ticks
        self.silence_s = silence_s if silence_s is not None else max(2.0, 100 * self.period_s)
        self.adopt_window_s = adopt_window_s if mode == "realtime" else 0.0
        self.flush_s = flush_s
        self.run_start_t: float | None = None  # realtime: mission time the run started or was adopted

    # ---- waiting ----

    async def _wait(self, condition: Callable[[], bool], timeout_s: float | None = None) -> bool:
        deadline = None if timeout_s is None else self.mono() + timeout_s
        while not condition():
            if self.stop.is_set():
                return False
            remaining = None if deadline is None else deadline - self.mono()
            if remaining is not None and remaining <= 0:
                return False
            self.changed.clear()
            try:
                await asyncio.wait_for(self.changed.wait(), timeout=min(0.5, remaining or 0.5))
            except TimeoutError:
                pass
        return True

    async def _sleep(self, delay_s: float) -> bool:
        """Wait delay_s; True if the run was stopped meanwhile."""
        try:
            await asyncio.wait_for(self.stop.wait(), timeout=max(0.0, delay_s))
            return True
        except TimeoutError:
            return False

    async def _join_or_adopt(self) -> bool:
        """Wait for every agent's hello; True instead if a running formation is to be adopted."""
        log.info("supervisor: waiting for agents %s of formation %r", self.roster.missing, self.keys.formation)
        started = self.mono()
        if self.adopt_window_s > 0:

            def either() -> bool:
                return not self.roster.missing or bool(self.watch.running(self.alive))

            await self._wait(either, self.adopt_window_s)
            if self.watch.running(self.alive) and not self.stop.is_set():
                await self._wait(lambda: self.watch.running(self.alive) == sorted(self.alive), GATHER_S)
                return True
        remaining = self.join_timeout_s - (self.mono() - started)
        ok = await self._wait(lambda: not self.roster.missing, remaining)
        if not ok and not self.stop.is_set():
            raise SupervisorError(
                f"agents {self.roster.missing} did not join formation {self.keys.formation!r}"
                f" within {self.join_timeout_s:g} s"
            )
        return False

    # ---- lockstep ----

    async def _run_lockstep(self) -> None:
        """Grant windows of ticks ahead of the slowest agent; record ticks as the logs complete them."""
        self.clock.set_origin(0.0)
        self.roster.start()
        self._start_stream()
        self._event("run-started", sorted(self.alive), t=0.0, mode=self.mode, run=self.run_id)
        every = self.mission.metrics_every(METRICS_HZ)
        last = self.mission.lockstep_ticks[-1]
        slowest = 0.0  # the longest one tick took to complete so far
        while self.done_k < last:
            if self.stop.is_set():
                return
            if self.issued_k < last and self.issued_k - self.done_k <= self.window_ticks // 2:
                self._grant(self.issued_k + 1)
            k = self.done_k + 1
            began = self.mono()
            timeout = max(self.tick_timeout_s, 10 * slowest)  # a slow formation is not a stuck one
            if await self._wait(functools.partial(self._progress, k), timeout):
                slowest = max(slowest, self.mono() - began)
            else:
                self._tick_timed_out(k, k * self.period_s, timeout)
            while self.done_k < last and self.roster.tick_complete(self.done_k + 1):
                self.done_k += 1
                k = self.done_k
                if k >= 1:
                    self._publish_edge_events(self.recorder.complete(k - 1))
                    if (k - 1) % every == 0:
                        self._publish_metrics(k - 1)
            self.roster.forget(self.done_k - 2)
            if not self.alive:
                raise SupervisorError("every agent has left the formation")
        self.ran_to_end = True

    def _progress(self, k: int) -> bool:
        """Tick k is complete, or the window needs topping up."""
        if self.roster.tick_complete(k):
            return True
        last = self.mission.lockstep_ticks[-1]
        return self.issued_k < last and self.issued_k - self.done_k <= self.window_ticks // 2

    def _grant(self, k: int) -> None:
        tick = self.mission.window(k, self.window_ticks, self.revision, self.run_id)
        tick.alive = sorted(self.roster.waiting)
        self.issued_k = tick.final
        self._put(self.keys.tick, tick)
        due = [(k, a, dx, dy) for a, dx, dy in tick.perturbations] + list(tick.later)
        for j, agent, dx, dy in due:
            self._event("perturbation", [agent], t=j * self.period_s, dx_m=dx, dy_m=dy, source="schedule")

    def _tick_timed_out(self, k: int, t: float, timeout: float) -> None:
        if self.stop.is_set():
            return
        silent = self.roster.stuck(k)
        self.roster.drop_silent(silent)
        log.warning(
            "supervisor: tick %d not reported by agents %s within %g s: no longer waited for", k, silent, timeout
        )
        for a in silent:
            self._event("agent-dropped", [a], t=t, reason="silent", tick=k, timeout_s=timeout)
        if not self.roster.waiting:
            raise SupervisorError(f"no agent reported tick {k} within {timeout:g} s (silent: {silent}): the run stops")

    # ---- realtime ----

    async def _clock_task(self) -> None:
        seq = 0
        while not self.stop.is_set():
            seq += 1
            self._put(
                self.keys.clock, Clock(seq=seq, t=self.mission_time(), ref_revision=self.revision, run=self.run_id)
            )
            await self._sleep(1.0 / CLOCK_HZ)

    async def _scheduled_perturbations(self) -> None:
        for planned in self.mission.perturbation_plan(self.adopted_at_t):
            if await self._sleep(planned.send_at - self.mission_time()):
                return
            p = planned.request
            ack = await self._forward_perturb(p)
            if ack.applied:
                self._event("perturbation", [p.agent], t=ack.t, dx_m=p.dx, dy_m=p.dy, source="schedule")
            else:
                log.warning("supervisor: scheduled perturbation of agent %d failed: %s", p.agent, ack.error)

    def _adopt(self) -> None:
        """Take over a running formation: its mission time, a higher revision, a new segment."""
        running = self.watch.running(self.alive)
        self.clock.set_origin(self.mono() + self.watch.mission_offset(running))
        t = self.adopted_at_t = self.mission_time()
        self.revision = max(self.revision, self.watch.revision) + 1
        for ev in self.recorder.events:  # heard while deciding: at the adoption, on the run's time
            ev["t"] = t
        self.roster.start()
        self._start_stream()
        self._put(self.keys.reference, self.reference_message())
        absent = sorted(self.roster.everyone - self.alive)
        self._event(
            "supervisor-adopted", sorted(self.alive), t=t, run=self.run_id, revision=self.revision, absent=absent,
            segment=self.segments,
        )  # fmt: skip
        log.info(
            "supervisor: adopted formation %r at mission time %.3f s (agents %s, revision %d, segment %d)",
            self.keys.formation, t, sorted(self.alive), self.revision, self.segments,
        )  # fmt: skip
        held = sorted((item for q in self.watch.held.values() for item in q), key=lambda item: item[0].t)
        self.watch.held.clear()
        for s, payload in held:
            if self.intake.admit(s, t):
                self._accept(s, payload)

    def _reference_taken(self) -> bool:
        """Every live agent has published a state under this supervisor's reference."""
        return all(self.revision_of.get(a, 0) >= self.revision for a in self.alive)

    async def _run_realtime(self, adopt: bool) -> None:
        if adopt:
            self._adopt()
            t = self.mission_time()
            if self.mission.over(t):  # nobody supervised the mission's end: not "completed"
                # The agents take Control(stop) only from the run whose reference they hold: let them
                # adopt this one first (a period or so), else they would wait out their orphan timeout.
                await self._wait(self._reference_taken, max(1.0, 10 * self.period_s))
                raise SupervisorError(
                    f"formation {self.keys.formation!r} adopted at mission time {t:.3f} s, past the end of its"
                    f" mission ({self.scenario.duration_s:g} s): its end was not supervised; the agents are stopped"
                )
        else:
            self.watch.held.clear()
            self.clock.set_origin(0.0)
            self.roster.start()
            self._start_stream()
            self._event("run-started", sorted(self.alive), t=0.0, mode=self.mode, run=self.run_id)
        self.run_start_t = self.mission_time()
        empty_since: float | None = None
        tasks = [asyncio.ensure_future(self._clock_task()), asyncio.ensure_future(self._scheduled_perturbations())]
        try:
            while not self.stop.is_set():
                t = self.mission_time()
                if self.mission.over(t):
                    self.ran_to_end = True
                    # The agents' logs trail their states by up to LOG_REALTIME_S: take the last ones in.
                    last = self.recorder.steps - 1
                    await self._wait(self._recorded_to(last), TAIL_WAIT_S + realtime_log_interval(self.scenario.size))
                    break
                k_done = self.mission.completed_up_to((self.recorder.last_input_tick[a - 1] for a in self.alive), t)
                if k_done is not None:
                    self._publish_edge_events(self.recorder.complete(k_done))
                    self._publish_metrics(k_done)
                empty_since = None if self.alive else (t if empty_since is None else empty_since)
                # A network outage (a router restart) takes every token at once: give them time to come back.
                if empty_since is not None and t - empty_since > max(EMPTY_S, self.silence_s):
                    raise SupervisorError(
                        f"every agent has left the formation (none for {max(EMPTY_S, self.silence_s):g} s)"
                    )
                await self._sleep(1.0 / METRICS_HZ)
            self._publish_edge_events(self.recorder.complete(self.recorder.steps - 1))
        finally:
            self.stop.set()
            for task in tasks:
                task.cancel()

    def _recorded_to(self, k: int) -> Callable[[], bool]:
        """Every live agent's input of tick k is recorded."""
        return lambda: all(self.recorder.last_input_tick[a - 1] >= k for a in self.alive)

    async def _housekeeping(self) -> None:
        """Every flush_s: the stream and held refusals (_flush); realtime, agents gone silent."""
        while True:
            await asyncio.sleep(self.flush_s)
            self._flush()
            if self.run_start_t is not None and self.mode == "realtime" and not self.stop.is_set():
                self._check_silence(self.mission_time(), self.run_start_t)

    def _check_silence(self, t: float, start_t: float) -> None:
        for a in sorted(self.alive - self.roster.silent):
            last = max(self.last_state_t.get(a, start_t), start_t)
            if t - last > self.silence_s:
                self.roster.drop_silent([a])
                log.warning("supervisor: no state from agent %d for %.3g s: lost until it is heard again", a, t - last)
                left = max(self.last_state_made.get(a, start_t), start_t)  # (silence counts arrivals)
                self._event("agent-dropped", [a], t=left, reason="silent", silence_s=self.silence_s)

    # ---- main ----

    async def run(self) -> dict[str, Any]:
        """Declare, wait for every agent (or adopt a running formation), run the mission, stop the
        agents, write the results. Raises SupervisorError (with .summary) if the run aborted."""
        failure: BaseException | None = None
        with contextlib.ExitStack() as stack:
            self._declare(stack, asyncio.get_running_loop())
            stack.callback(setattr, self, "closed", True)  # first thing on the way out: late callbacks put nothing
            house = asyncio.ensure_future(self._housekeeping())
            stack.callback(house.cancel)
            try:
                self._event("ready", [], who="supervisor", formation=self.keys.formation, mode=self.mode)
                self._put(self.keys.reference, self.reference_message())
                adopt = await self._join_or_adopt()
                if not self.stop.is_set():
                    heap.settle()
                    how = "adopted: the" if adopt else f"all {self.scenario.size} agents ready;"
                    log.info("supervisor: %s %s run starts", how, self.mode)
                    await (self._run_lockstep() if self.mode == "lockstep" else self._run_realtime(adopt))
            except BaseException as exc:  # the results are written whatever happened
                failure = exc
                if not isinstance(exc, Exception):  # cancelled, KeyboardInterrupt, SystemExit
                    self.requested = "interrupted"
                else:
                    self.requested, self.error = "aborted", str(exc) or type(exc).__name__
            summary = self._finish()
        if isinstance(failure, SupervisorError):
            failure.summary = summary
        if failure is not None:
            raise failure
        return summary


__all__ = ["Supervisor", "SupervisorError", "exit_code", "on_loop", "request_perturbation"]
