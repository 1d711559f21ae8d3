"""What the supervisor does when: the mission plan, as pure functions (no I/O, no clock, no bus).

Lockstep: ticks k = 0 .. steps + 1 (t_k = k * period; the last one only collects the inputs of
tick `steps`) are granted in windows (`window`), each tick with the scheduled perturbations due at
k; tick k is complete once every agent it waits for has reported it (an agent silent for the tick
timeout is no longer waited for, until it reports again).
Realtime: the mission clock runs until duration + 2 periods; a tick counts as complete once every
live agent has reported its input, or a second after it; scheduled perturbations are sent
PERTURB_LEAD_S before they are due and applied by the agents at their first tick t >= t_s.
Adoption (realtime): a new supervisor that hears a formation already running (RunningFormation)
continues its mission time instead of starting one.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Collection, Iterable
from dataclasses import dataclass

from swarm.core.schedule import displacements_by_tick, steps_in
from swarm.runtime.protocol.messages import AgentState, Perturb, Tick
from swarm.scenario import Scenario, parse_scenario_json
from swarm.scenario.conditions import enforce

#: Realtime: scheduled perturbations are sent this long before they are due.
PERTURB_LEAD_S = 0.5
#: Realtime: a tick counts as complete this long after it, whoever has reported it.
COMPLETE_AFTER_S = 1.0


@dataclass(frozen=True)
class PlannedPerturbation:
    """Realtime: send `request` to its agent at mission time `send_at`."""

    send_at: float
    request: Perturb


class Mission:
    """The plan of one run: a scenario's duration and perturbations on the supervisor's period."""

    def __init__(self, scenario: Scenario, period_s: float) -> None:
        if period_s <= 0:
            raise ValueError(f"period must be positive, not {period_s!r}")
        self.period_s = period_s
        self.duration_s = scenario.duration_s
        self.steps = steps_in(scenario.duration_s, period_s)
        #: lockstep: {tick: [(agent, dx, dy)]}, on this period's grid (the scenario's own with dt = period)
        self.due = displacements_by_tick(((p.t_s, p.agent, p.dx_m, p.dy_m) for p in scenario.perturbations), period_s)
        self._scheduled = sorted(scenario.perturbations, key=lambda p: p.t_s)

    @property
    def samples(self) -> int:
        """Recorded ticks: t_k for k = 0 .. steps."""
        return self.steps + 1

    # ---- lockstep ----

    @property
    def lockstep_ticks(self) -> range:
        """Ticks to put: 0 .. steps + 1 (tick steps + 1 only collects the inputs of tick steps)."""
        return range(self.steps + 2)

    def tick(self, k: int, ref_revision: int, run: str = "") -> Tick:
        """The Tick message that starts lockstep tick k (of run `run`)."""
        due = list(self.due.get(k, []))
        return Tick(k=k, t=k * self.period_s, perturbations=due, ref_revision=ref_revision, run=run)

    def window(self, k: int, size: int, ref_revision: int, run: str = "") -> Tick:
        """The Tick that grants ticks k .. k + size - 1 (not past the last), with their scheduled
        perturbations."""
        last = min(k + size - 1, self.lockstep_ticks[-1])
        tick = self.tick(k, ref_revision, run)
        tick.last = last
        tick.later = [(j, a, dx, dy) for j in sorted(self.due) if k < j <= last for a, dx, dy in self.due[j]]
        return tick

    def metrics_every(self, metrics_hz: float) -> int:
        """Lockstep: publish metrics every this many ticks (about metrics_hz in simulated time)."""
        return max(1, int(round(1.0 / (metrics_hz * self.period_s))))

    def progress(self, k: int) -> float:
        return min(1.0, k / max(1, self.steps))

    # ---- realtime ----

    def over(self, t: float) -> bool:
        """Realtime: the run ends at mission time duration + 2 periods (the last inputs are in)."""
        return t >= self.duration_s + 2 * self.period_s

    def completed_up_to(self, last_input_ticks: Iterable[int], t: float) -> int | None:
        """Realtime: the last complete tick at mission time t, given each live agent's last input
        tick; None while no agent is live or no tick is complete yet."""
        ticks = [int(k) for k in last_input_ticks]
        if not ticks:
            return None
        k_done = max(min(ticks), int((t - COMPLETE_AFTER_S) / self.period_s))
        return k_done if k_done >= 0 else None

    def perturbation_plan(self, after_t: float | None = None) -> list[PlannedPerturbation]:
        """Realtime: the scheduled perturbations in due order, each sent PERTURB_LEAD_S early
        (at once if that is before the start); with after_t (an adopted run), only those due then
        or later."""
        return [
            PlannedPerturbation(
                send_at=max(0.0, p.t_s - PERTURB_LEAD_S),
                request=Perturb(agent=p.agent, dx=p.dx_m, dy=p.dy_m, t_apply=p.t_s),
            )
            for p in self._scheduled
            if after_t is None or p.t_s >= after_t
        ]


def retuned(current: Scenario, text: str | bytes, period_s: float, allowed: tuple[str, ...] = ()) -> Scenario:
    """The scenario a set-reference request puts in force: the new reference, law and gains with the
    running formation's name and duration. Raises (ScenarioError, ConditionError, ValueError) if the
    JSON is not a scenario, changes the number of robots or breaks a condition not allowed."""
    new = parse_scenario_json(text, source="reference")
    if new.size != current.size:
        raise ValueError(f"the formation has {current.size} robots, the new reference {new.size}")
    enforce(new.replace(dt_s=period_s), tuple(allowed))
    return new.model_copy(update={"formation": current.formation, "duration_s": current.duration_s})


def tick_complete(alive: Collection[int], reported: Collection[int]) -> bool:
    """Lockstep: every live agent has reported the tick (vacuously true with nobody live)."""
    return set(alive) <= set(reported)


class Roster:
    """Who is in the formation: live agents (liveliness tokens), ready ones (their hello, a state
    with tick < 0, while live), which agents reported which tick, and during the run the agents a
    lockstep tick waits for (`waiting`) and the live ones dropped for silence (`silent`)."""

    def __init__(self, size: int) -> None:
        self.everyone = set(range(1, size + 1))
        self.alive: set[int] = set()
        self.ready: set[int] = set()
        self.reported: dict[int, set[int]] = {}
        self.waiting: set[int] = set()
        self.silent: set[int] = set()
        self._floor = 0  # reports of older ticks are not kept

    def join(self, agent: int) -> bool:
        """A token appeared; True if the agent is new."""
        new = agent not in self.alive
        self.alive.add(agent)
        return new

    def leave(self, agent: int) -> bool:
        """A token went; True if the agent was live (it is no longer ready, waited for or silent)."""
        was = agent in self.alive
        for group in (self.alive, self.ready, self.waiting, self.silent):
            group.discard(agent)
        return was

    def report(self, agent: int, tick: int) -> None:
        if tick < 0:
            self.ready.add(agent)
        elif tick >= self._floor:
            self.reported.setdefault(tick, set()).add(agent)

    def start(self) -> None:
        """The run starts: lockstep ticks wait for every live agent."""
        self.waiting = set(self.alive)

    def heard(self, agent: int) -> bool:
        """A state of the run from a live agent: it is waited for again (an agent that rejoined
        enters the barrier with the tick it reports). True if it had been dropped as silent."""
        if agent not in self.alive:
            return False
        self.waiting.add(agent)
        was = agent in self.silent
        self.silent.discard(agent)
        return was

    def drop_silent(self, agents: Collection[int]) -> None:
        """Live agents that stopped reporting: no longer waited for, until heard again."""
        self.waiting.difference_update(agents)
        self.silent.update(set(agents) & self.alive)

    @property
    def missing(self) -> list[int]:
        """Agents not yet live and ready (the run starts when there are none)."""
        return sorted(self.everyone - (self.ready & self.alive))

    def tick_complete(self, k: int) -> bool:
        return tick_complete(self.waiting, self.reported.get(k, ()))

    def stuck(self, k: int) -> list[int]:
        """The agents tick k still waits for."""
        return sorted(self.waiting - self.reported.get(k, set()))

    def forget(self, k: int) -> None:
        """Drop the reports of ticks up to k (lockstep keeps only the last two)."""
        for old in [t for t in self.reported if t <= k]:
            del self.reported[old]
        self._floor = max(self._floor, k + 1)


class RunningFormation:
    """Realtime, before its join wait: evidence that the formation is already running (a new
    supervisor adopts it). Per agent: how many states of tick >= 0 with increasing t arrived, the
    latest offset (t - local receipt), the highest reference revision, and the last `keep` states
    (recorded once the run is adopted)."""

    def __init__(self, min_states: int = 3, keep: int = 128) -> None:
        self.min_states = min_states
        self.flow: dict[int, int] = {}
        self.last_t: dict[int, float] = {}
        self.offset: dict[int, float] = {}
        self.revision = 0
        self.held: dict[int, deque[tuple[AgentState, bytes]]] = {}
        self._keep = keep

    def see(self, s: AgentState, payload: bytes, received_at: float) -> None:
        if s.tick < 0:
            return
        if s.agent not in self.last_t or s.t > self.last_t[s.agent]:
            self.flow[s.agent] = self.flow.get(s.agent, 0) + 1
            self.last_t[s.agent] = s.t
        self.offset[s.agent] = max(self.offset.get(s.agent, -math.inf), s.t - received_at)
        self.revision = max(self.revision, s.ref_revision)
        self.held.setdefault(s.agent, deque(maxlen=self._keep)).append((s, payload))

    def running(self, alive: Collection[int]) -> list[int]:
        """The live agents that are publishing a run's states (adopt if any)."""
        return sorted(a for a in alive if self.flow.get(a, 0) >= self.min_states)

    def mission_offset(self, agents: Collection[int]) -> float:
        """Mission time minus local time, as these agents see it: the median of their offsets (one
        forged sender cannot move it far)."""
        offsets = sorted(self.offset[a] for a in agents if a in self.offset)
        return offsets[len(offsets) // 2] if offsets else 0.0


__all__ = [
    "COMPLETE_AFTER_S",
    "PERTURB_LEAD_S",
    "Mission",
    "PlannedPerturbation",
    "Roster",
    "RunningFormation",
    "retuned",
    "tick_complete",
]
