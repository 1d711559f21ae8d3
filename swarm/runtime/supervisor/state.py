"""What a supervised run is: every knob in one SupervisorOptions, and the RunState the supervisor's
parts share (scenario, mode, period, run id, roster, reference revision, the clocks, the progress,
and how the run is heading to end). Its waits (`wait_for`, `sleep`) go through the injected
LocalClock (swarm.runtime.clock), so a whole run can go by in virtual time.
"""

from __future__ import annotations

import asyncio
import secrets
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from swarm.runtime.clock import LocalClock, MissionClock, RealClock
from swarm.runtime.protocol.cadence import MAX_WINDOW
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import Reference
from swarm.runtime.recording.stream import FLUSH_S
from swarm.runtime.supervisor.mission import Mission, Roster
from swarm.scenario import Scenario
from swarm.scenario.conditions import Violation

#: Lockstep: ticks granted per Tick message (swarm.runtime.protocol.messages.Tick).
WINDOW_TICKS = 256
#: Realtime: watch this long for a formation already running before waiting for hellos.
ADOPT_WINDOW_S = 2.0
#: Realtime: the mission clock goes out this often. Metrics: about this often in mission time.
CLOCK_HZ = 20.0
METRICS_HZ = 5.0
#: A wait for a condition looks at it again at least this often (not every change sets `changed`).
POLL_S = 0.5


class SupervisorError(RuntimeError):
    """The run could not go on (agents missing, all gone or silent); `summary` is what was written."""

    summary: dict[str, Any] | None = None


@dataclass(frozen=True)
class SupervisorOptions:
    """Every knob of a supervisor (None: the default said here).

    period_s         the mission's period (lockstep: the scenario's dt; realtime: 20 ms)
    violations       the scenario's conditions it runs despite (in the header and the results)
    join_timeout_s   how long to wait for every agent's hello
    allowed          conditions a retuned reference may break (swarm.scenario.conditions)
    clock            the local clock every wait goes through (a VirtualClock in tests)
    tick_timeout_s   lockstep: a tick waits this long for its reports (default max(2 s, 100 periods),
                     and at least 10 times the slowest tick so far), then goes on without the silent
    silence_s        realtime: a live agent with no state for this long is lost until heard again
                     (default max(2 s, 100 periods))
    adopt_window_s   realtime: watch this long for a running formation to adopt (0: never)
    flush_s          the stream's flush interval (swarm.runtime.recording.stream)
    window_ticks     lockstep: ticks granted per Tick (the agents run through them by themselves;
                     the next window goes out when half of this one is complete)
    max_seq_step, state_window_s   the state intake's bounds (swarm.runtime.protocol.intake: 10^6, 2 s)
    run_id           default: 16 random hex digits
    """

    period_s: float | None = None
    violations: Sequence[Violation] = ()
    join_timeout_s: float = 60.0
    allowed: tuple[str, ...] = ()
    clock: LocalClock = field(default_factory=RealClock)
    tick_timeout_s: float | None = None
    silence_s: float | None = None
    adopt_window_s: float = ADOPT_WINDOW_S
    flush_s: float = FLUSH_S
    window_ticks: int = WINDOW_TICKS
    max_seq_step: int | None = None
    state_window_s: float | None = None
    run_id: str | None = None


class RunState:
    """The run as every part of the supervisor sees it. Lockstep progress: `issued_k` (the last tick
    granted) and `done_k` (the last tick every waited-for agent has reported). Per agent, since the
    run started: the mission time its last state was accepted, that state's own time (an absence is
    a stretch of mission time with no state from it, so a backlog delivered late that fills the
    stretch was no absence) and its reference revision."""

    def __init__(self, scenario: Scenario, mode: str, options: SupervisorOptions) -> None:
        if mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be lockstep or realtime, not {mode!r}")
        if not 1 <= options.window_ticks <= MAX_WINDOW:
            raise ValueError(f"window_ticks must be 1 .. {MAX_WINDOW}, not {options.window_ticks}")
        self.scenario = scenario
        self.mode = mode
        self.keys = Keys(scenario.formation)
        self.period_s = (
            options.period_s if options.period_s is not None else (scenario.dt_s if mode == "lockstep" else 0.02)
        )
        self.mission = Mission(scenario, self.period_s)
        self.run_id = options.run_id or secrets.token_hex(8)
        self.allowed = options.allowed
        self.violations = list(options.violations)
        self.local = options.clock
        self.clock = MissionClock(self.local.now)  # set when the run starts or is adopted
        self.revision = 1
        self.roster = Roster(scenario.size)
        self.alive = self.roster.alive  # live agents (the roster's set)
        self.issued_k = -1
        self.done_k = -1
        self.last_state_t: dict[int, float] = {}
        self.last_state_made: dict[int, float] = {}
        self.revision_of: dict[int, int] = {}
        self.requested = "completed"  # what the run is heading for: "interrupted", "aborted" override
        self.ran_to_end = False
        self.error: str | None = None
        self.adopted_at_t: float | None = None
        self.run_start_t: float | None = None  # realtime: mission time the run started or was adopted
        self.changed = asyncio.Event()  # something a wait may be waiting for happened
        self.stop = asyncio.Event()

    def interrupt(self) -> None:
        """Ctrl-C / SIGTERM: stop now; the recording is still written."""
        self.requested = "interrupted"
        self.stop.set()
        self.changed.set()  # wake a wait at once

    def mission_time(self) -> float:
        """Lockstep: the time of the tick in progress (the first not complete); realtime: the mission
        clock (0 before the run)."""
        if self.mode == "lockstep":
            return max(min(self.done_k + 1, self.mission.lockstep_ticks[-1]), 0) * self.period_s
        return self.clock.now() if self.clock.ready else 0.0

    def latest_allowed_t(self) -> float:
        """The mission time states may be stamped up to (plus the intake's window): lockstep, the
        last tick issued (a window of ticks runs ahead of the tick in progress); realtime, the clock."""
        if self.mode == "lockstep":
            return max(self.issued_k, 0) * self.period_s
        return self.mission_time()

    @property
    def t0(self) -> float | None:
        """The local instant of mission time 0; None before the run started or was adopted."""
        return self.clock.local_time_of(0.0) if self.clock.ready else None

    def reference_message(self) -> Reference:
        scenario_json = self.scenario.model_dump_json()
        return Reference(
            revision=self.revision, scenario_json=scenario_json, mode=self.mode, period_s=self.period_s, run=self.run_id
        )

    # ---- waiting (on the local clock) ----

    async def wait_for(self, condition: Callable[[], bool], timeout_s: float | None = None) -> bool:
        """Wait until condition() holds (True), at most timeout_s; False if it timed out or the run
        was stopped. The condition is looked at whenever `changed` is set, and every POLL_S."""
        local = self.local
        deadline = None if timeout_s is None else local.now() + timeout_s
        while not condition():
            if self.stop.is_set():
                return False
            remaining = None if deadline is None else deadline - local.now()
            if remaining is not None and remaining <= 0:
                return False
            self.changed.clear()
            await local.wait(self.changed, min(POLL_S, remaining or POLL_S))
        return True

    async def sleep(self, delay_s: float) -> bool:
        """Wait delay_s; True if the run was stopped meanwhile."""
        return await self.local.wait(self.stop, max(0.0, delay_s))


__all__ = [
    "ADOPT_WINDOW_S",
    "CLOCK_HZ",
    "METRICS_HZ",
    "WINDOW_TICKS",
    "RunState",
    "SupervisorError",
    "SupervisorOptions",
]
