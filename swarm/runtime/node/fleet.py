"""A node's B robots as the core sees them: their plants, the core that runs the law for all of
them at once (swarm/core/step.py), their displacements, and what their last act did (LastAct).

    own error (observe, at t_k, on the desired states) -> law (act: limits, safety filter) -> plant

The desired states come from a grid of ticks evaluated in one call (desired_over, desired_at),
as the simulator evaluates its whole grid: the reference costs a fraction per tick.

A robot whose law fails (a plug-in that raises or returns non-finite inputs; the core halts it,
swarm/core/general.py) says so in every state it publishes from then on (AgentState.law_failed,
LastAct.law_failed): the supervisor records a "law_failed" event and the run ends degraded; the
other robots go on.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from swarm.core.exchange import Commands, Sensed
from swarm.core.plants import halt_inputs
from swarm.core.reference import DesiredStates
from swarm.core.step import Neighbours, Observation
from swarm.runtime.node.health import Health
from swarm.runtime.node.perturbations import Perturbations
from swarm.runtime.node.states import LastAct
from swarm.runtime.protocol.admission import Inbound
from swarm.runtime.protocol.cadence import DESIRED_AHEAD
from swarm.runtime.protocol.formation import FormationView
from swarm.runtime.protocol.keys import Keys

log = logging.getLogger("swarm.agent")


class Fleet:
    def __init__(
        self,
        ids: list[int],
        view: FormationView,
        options: Any,
        keys: Keys,
        inbound: Inbound,
        health: Health,
        resume: dict[int, tuple[float, float, float]] | None = None,
    ) -> None:
        self.ids = ids
        self.index = {i: b for b, i in enumerate(ids)}
        self.health = health
        resume = resume or {}
        if resume:
            log.info("agents %s: resuming robots %s where they were last recorded", ids, sorted(resume))
        start = [
            options.pose if options.pose is not None else resume.get(i, view.scenario.robots[i - 1].initial)
            for i in ids
        ]
        self.plants = view.scenario.plants([i - 1 for i in ids], start)
        self.perturbations = Perturbations(keys, inbound, options.max_perturbation_m)
        self.last = LastAct(ids)
        self.k = -1  # the tick in progress
        self._desired: tuple[Any, int, DesiredStates] | None = None  # (core, first tick, desired states)
        self.retune(view)

    def retune(self, view: FormationView) -> None:
        self.view = view
        old = getattr(self, "core", None)
        self.core = view.scenario.core([i - 1 for i in self.ids])
        if old is not None and hasattr(old, "failed_at") and hasattr(self.core, "failed_at"):
            self.core.failed_at = old.failed_at.copy()  # a robot halted for its law stays halted
        self.two_exchanges = self.core.exchanges == 2
        self.rates = self.two_exchanges or "error_rate" in self.core.reads  # e_j' or error rates on the wire
        self._plant_rows = getattr(self.core, "plants", None)
        self.own = np.array(self.ids, dtype=np.int64)
        self.may = np.zeros((len(self.ids), view.size + 1), dtype=bool)  # by id: who each may couple with
        for b, i in enumerate(self.ids):
            self.may[b, list(view.potential(i))] = True

    # ---- the desired states ----

    def desired_over(self, first: int, last: int) -> DesiredStates:
        """The desired states of ticks first..last (t_j = j * period), in one call; kept for desired_at."""
        d = self.core.desired(np.arange(first, last + 1) * self.view.period_s)
        self._desired = (self.core, first, d)
        return d

    def desired_at(self, k: int) -> tuple[DesiredStates, int]:
        """The desired states holding tick k and its sample in them (a grid of DESIRED_AHEAD ticks
        from k when the last one does not hold it)."""
        c = self._desired
        if c is None or c[0] is not self.core or not c[1] <= k < c[1] + DESIRED_AHEAD:
            self.desired_over(k, k + DESIRED_AHEAD - 1)
            c = self._desired
            assert c is not None
        return c[2], k - c[1]

    # ---- own error, displacements, law, plant ----

    def observe(self, t: float, desired: DesiredStates | None = None, sample: int = 0) -> Observation:
        return self.core.observe(t, self.plants.state, desired, sample)

    def perturb(self, t: float, k: int, scheduled: list[tuple[int, float, float]]) -> None:
        self.perturbations.apply_due(t, k, scheduled, self.plants, self.index)

    def queue_perturbation(self, agent: int, query: Any, now_t: float) -> None:
        self.perturbations.request(agent, query, now_t, self.view.scenario.duration_s)

    def act(
        self,
        k: int,
        obs: Observation,
        nbrs: Neighbours,
        nbr_ids: list[list[int]],
        dt: float,
        halted: bool = False,
        sensed: Sensed | None = None,
    ) -> None:
        """The law on the chosen neighbours, then the plants over dt (halted: v = omega = 0)."""
        cmd = self.core.act(obs, nbrs, dt, sensed, predict=False)  # the plants integrate (command below)
        b = len(self.ids)
        last = self.last
        for failure in self.core.drain_failures():
            self._law_failed(failure.index + 1, failure.law, failure.t, failure.reason)
        last.halted = halted
        if halted:
            v, w = np.zeros(b), np.zeros(b)
            u = halt_inputs(self._plant_rows, obs.state if obs.state is not None else obs.q, dt)
        else:
            v, w = cmd.v, cmd.omega
            u = cmd.plant_inputs()  # limited (and filtered); (F, tau) for dynamic unicycles
        self.plants.command(*u, dt)
        last.v, last.omega, last.tick, last.u = v, w, k, u
        self._note_applied(cmd, halted)
        last.neighbours = nbr_ids
        deg = self.view.max_degree
        if deg is not None:
            over = sum(len(row) > deg for row in nbr_ids)
            if over and self.health.degree_exceeded == 0:
                log.warning(
                    "agents %s: more neighbours than the graph's max_degree %d: the sampled-stability "
                    "bound assumed at most that many",
                    self.ids,
                    deg,
                )
            self.health.degree_exceeded += over

    def _law_failed(self, robot: int, law: str, t: float, reason: str) -> None:
        """Robot `robot`'s law failed at t: it is halted (by the core) and its states say why."""
        if self.last.law_failed is None:
            self.last.law_failed = ["" for _ in self.ids]
        self.last.law_failed[self.index[robot]] = f"law {law!r} at t = {t:.6g} s: {reason}"[:500]
        log.error(
            "robot %d: its law %r failed at t = %.6g s (%s); it is halted, the others go on", robot, law, t, reason
        )

    def _note_applied(self, cmd: Commands, halted: bool) -> None:
        """What the state messages report besides the law's (v, omega): the inputs the safety filter
        let through (or the dynamic unicycles' measured velocities), and what the filter did."""
        if cmd.safety is None and cmd.force is None:
            return
        if halted:
            self.last.applied = [[0.0, 0.0] for _ in self.ids]
        else:
            self.last.applied = [[float(a), float(c)] for a, c in zip(cmd.v_applied, cmd.omega_applied, strict=True)]
        if cmd.safety is not None:
            self.last.safety = (cmd.safety.active, cmd.safety.feasible)

    def hold(self, seconds: float) -> None:
        """The robots keep their last input (a realtime tick came whole periods late); halted
        robots keep standing (a dynamic unicycle brakes over `seconds`)."""
        if self.last.halted:
            self.plants.command(*halt_inputs(self._plant_rows, self.plants.state, seconds), seconds)
            return
        self.plants.command(*self.last.u, seconds)
