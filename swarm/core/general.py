"""The tick of any law on any plant: FormationCore's calls for formations whose robots' laws or
plants differ, or are not "Chapter 4 laws on kinematic unicycles" (that one keeps FormationCore's
own path). One call per law: the robots sharing a law are one group, and each group's law object
(swarm.core.laws.protocol: built-in, swarm.core.laws.builtin, or a plug-in) is called once with
LawInputs for its rows. What each law needs its neighbours to publish is its `reads` (the
built-in laws' are in swarm.core.step's docstring):

- the Chapter 4 laws couple world-frame errors e_j; the Chapter 3 laws (3.7), (3.38) robot-frame
  errors (3.5), each rotated by the sender's heading theta_j; cascade-dynamic (3.28) also the
  neighbours' robot-frame error rates (Observation.error_rate) and commands (F, tau);
- the car-like laws (5.19), (5.36) need the neighbours' e_j' of the same instant: a second
  exchange (act_speed, then Neighbours.with_e_rate; swarm.core.step). Every robot of a formation
  with such a law takes part in it, so `exchanges` is the formation's, not the batch's.

Desired states: the car-likes' are (5.3)-(5.4) (forward heading; v^d' and theta^d'' from the same
analytic derivatives), the others' (4.2), (3.4); the dynamic law's accelerations come from
swarm.core.laws.chapter3.reference_rates.

A plug-in law that raises or returns non-finite inputs at run time halts its robot(s) from then on
(zero inputs, or the plant's `halt`); `drain_failures` hands the runner what failed (a LawFailure
per robot) for its recording. Robots of a group are isolated by calling the law on each alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from swarm.core.errors import heading_error, tracking_error
from swarm.core.feedforward import FullDesired, full_desired, robot_frame
from swarm.core.gains import FormationGains
from swarm.core.geometry import FloatArray
from swarm.core.graph import BoolArray
from swarm.core.law_guard import LawGuard
from swarm.core.laws import LawConfig
from swarm.core.laws.chapter3 import error_rates
from swarm.core.laws.chapter5.backstepping import world_error_rate
from swarm.core.laws.protocol import LawInputs, PerRobot, masked
from swarm.core.plant import ActuatorLimits
from swarm.core.plants import PlantRows, halt_inputs
from swarm.core.plants import rate as plant_rate
from swarm.core.plants import step as plant_step
from swarm.core.reference import DesiredStates, HeadingMode, Shape, Trajectory
from swarm.core.registry import BoundLaw, bind_law
from swarm.core.safety import SafetyConfig
from swarm.core.step import (
    Commands,
    FormationCore,
    IntArray,
    LawFailure,
    Neighbours,
    Observation,
    SafetyOutcome,
    Sensed,
    SpeedStage,
)


@dataclass(frozen=True)
class ExtraGains:
    """Per-robot gains beyond FormationGains, (N,) each (zero where unused): c_i^z (5.35), and
    c_i^vx, c_i^vv, c_i^omega (3.28)."""

    c_z: FloatArray
    c_vx: FloatArray
    c_vv: FloatArray
    c_omega: FloatArray

    @staticmethod
    def zeros(n: int) -> ExtraGains:
        return ExtraGains(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n))


@dataclass(frozen=True)
class _Group:
    law: BoundLaw
    rows: IntArray
    whole: bool  # the group is the whole batch, in order (no slicing)
    per_robot: PerRobot


class GeneralCore(FormationCore):
    """The laws `laws` (one per robot of the batch: LawConfigs or bound laws, robots sharing one
    object or equal LawConfigs forming a group) on the plants `plants`, B robots (0-based indices)."""

    def __init__(
        self,
        laws: Sequence[LawConfig | BoundLaw],
        plants: PlantRows,
        trajectory: Trajectory,
        shape: Shape,
        heading: HeadingMode,
        gains: FormationGains,
        extra: ExtraGains,
        limits: ActuatorLimits,
        indices: Sequence[int],
        exchanges: int = 1,
        safety: SafetyConfig | None = None,
    ) -> None:
        first = laws[0]
        super().__init__(first, trajectory, shape, heading, gains, limits, indices, safety)
        if len(laws) != self.size or plants.size != self.size:
            raise ValueError(f"{len(laws)} laws and {plants.size} plants for {self.size} robots")
        self.plants = plants
        self.exchanges = exchanges
        idx = self.indices
        per_robot = PerRobot(
            extra.c_z[idx].copy(),
            extra.c_vx[idx].copy(),
            extra.c_vv[idx].copy(),
            extra.c_omega[idx].copy(),
            plants.wheelbase_m,
            plants.mass_kg,
            plants.inertia_kg_m2,
        )
        self._per_robot = per_robot
        grouped: dict[object, tuple[BoundLaw, list[int]]] = {}
        for b, law in enumerate(laws):
            key = law if isinstance(law, LawConfig) else id(law)
            if key not in grouped:
                grouped[key] = (bind_law(law), [])
            grouped[key][1].append(b)
        self.groups: list[_Group] = []
        for bound, rows in grouped.values():
            r = np.asarray(rows, dtype=np.int64)
            whole = r.size == self.size
            self.groups.append(_Group(bound, r, whole, per_robot if whole else per_robot.rows(r)))
        self.laws = [g.law for g in self.groups]
        self.reads = frozenset(f for g in self.groups for f in g.law.reads)
        self._car = np.flatnonzero(plants.carlike)
        self._dyn = np.flatnonzero(plants.dynamic)
        self._other = np.setdiff1d(np.arange(self.size), self._car)
        # The sub-shapes once (the reversible heading's branch table is cached per shape object).
        self._shape_other, self._shape_car, self._shape_dyn = (
            self.shape.robots(r.tolist()) if r.size else self.shape for r in (self._other, self._car, self._dyn)
        )
        self.guard = LawGuard(self.indices)

    @property
    def state_width(self) -> int:
        return self.plants.width

    # ---- observe ----

    def desired(self, times: ArrayLike) -> FullDesired:
        shapes = (self._shape_other, self._shape_car, self._shape_dyn)
        rows = (self._other, self._car, self._dyn)
        return full_desired(self.trajectory, shapes, rows, self.heading, self.plants.wheelbase_m, times, self.size)

    def observe(self, t: float, q: FloatArray, desired: DesiredStates | None = None, k: int = 0) -> Observation:
        """As FormationCore.observe, for full states q (B, W) (swarm.core.plants: plants.state)."""
        state = np.asarray(q, dtype=float)
        if state.ndim != 2 or state.shape[1] != self.state_width:
            raise ValueError(
                f"observe takes the full states (B, {self.state_width}) of these plants (plants.state), "
                f"got shape {state.shape}"
            )
        d = desired if desired is not None else self.desired(np.array([t]))
        if desired is None:
            k = 0
        pose = state[:, :3]
        e = tracking_error(d.p[k], pose[:, :2])
        theta_e = heading_error(d.theta[k], pose[:, 2])
        dv = getattr(d, "dv", None)
        dw = getattr(d, "domega", None)
        rates = None
        cv, cw = self.plants.column("v"), self.plants.column("omega")
        if "error_rate" in self.reads and cv is not None and cw is not None:
            err = robot_frame(e, theta_e, pose[:, 2])
            rates = error_rates(err, state[:, cv], state[:, cw], d.v[k], d.omega[k])
        return Observation(
            t,
            pose,
            d.p[k],
            d.theta[k],
            d.v[k],
            d.omega[k],
            e,
            theta_e,
            state,
            rates,
            None if dv is None else dv[k],
            None if dw is None else dw[k],
        )

    def all_visible(self, obs: Observation, adjacency: BoolArray) -> Neighbours:
        base = super().all_visible(obs, adjacency)
        n = self.size
        rates = None if obs.error_rate is None else np.broadcast_to(obs.error_rate, (n, n, 3))
        return Neighbours(base.index, base.e, base.theta_e, np.broadcast_to(obs.q[:, 2], (n, n)), rates)

    # ---- the laws ----

    def law_inputs(self, obs: Observation, nbrs: Neighbours, speed_only: bool = False) -> LawInputs:
        """Every robot's LawInputs (a group's are its rows of them)."""
        state = obs.state if obs.state is not None else obs.q
        d = (obs.p_d, obs.theta_d, obs.v_d, obs.omega_d, obs.dv_d, obs.domega_d)
        g = self.gains_for(nbrs)
        return LawInputs(
            obs.t, self.indices, state, obs.e, obs.theta_e, *d, nbrs, g, self._per_robot, self.limits, speed_only
        )

    def group_inputs(self, x: LawInputs, group: _Group) -> LawInputs:
        sub = x if group.whole else replace(x.rows(group.rows), per_robot=group.per_robot)
        nbrs = masked(sub.nbrs, group.law.reads)
        return sub if nbrs is sub.nbrs else replace(sub, nbrs=nbrs)

    def _law_outputs(self, obs: Observation, nbrs: Neighbours, speed_only: bool) -> tuple[FloatArray, FloatArray]:
        """(u1, u2) of every robot from its group's law; halted robots' zero."""
        b = self.size
        u1, u2 = np.zeros(b), np.zeros(b)
        x = self.law_inputs(obs, nbrs, speed_only)
        halted = self.failed_at <= obs.t
        for group in self.groups:
            r = group.rows
            xg = self.group_inputs(x, group)
            live = ~halted[r]
            if not live.all():
                if not live.any():
                    continue
                xg = xg.rows(np.flatnonzero(live))
                r = r[live]
            a, c = self.guard.call(group.law, xg, r, obs.t, speed_only)
            u1[r], u2[r] = a, c
        return u1, u2

    def drain_failures(self) -> list[LawFailure]:
        """The law failures since the last call (each robot once)."""
        return self.guard.drain()

    @property
    def failed_at(self) -> FloatArray:
        """When each robot's law failed (inf: it runs); settable (a node's new core after a retune)."""
        return self.guard.failed_at

    @failed_at.setter
    def failed_at(self, value: FloatArray) -> None:
        self.guard.failed_at = np.array(value, dtype=float)

    def _laws(self, obs: Observation, nbrs: Neighbours, steer: bool) -> tuple[FloatArray, ...]:
        """(v, omega, force, torque) of every robot: for force-driven plants v, omega are the
        measured velocities; force/torque NaN for the others. `steer` False: the speed stage."""
        u1, u2 = self._law_outputs(obs, nbrs, speed_only=not steer)
        if not self.plants.forced:
            return u1, u2, np.full(self.size, np.nan), np.full(self.size, np.nan)
        state = obs.state if obs.state is not None else obs.q
        cv, cw = self.plants.column("v"), self.plants.column("omega")
        v = state[:, cv].copy() if cv is not None else np.zeros(self.size)
        w = state[:, cw].copy() if cw is not None else np.zeros(self.size)
        return v, w, u1, u2

    def backstepping_errors(self, obs: Observation, nbrs: Neighbours) -> FloatArray:
        """z_i = l mubar_i - v_i tan(phi_i) of (5.30) for the car-likes (NaN for the other robots):
        the terms the Lyapunov functions of Chapter 5 and of mixed formations add (docs/theory.md §8)."""
        z = np.full(self.size, np.nan)
        x = self.law_inputs(obs, nbrs, speed_only=True)
        for group in self.groups:
            error = getattr(group.law.impl, "backstepping_error", None)
            if error is not None:
                z[group.rows] = error(self.group_inputs(x, group))
        return z

    # ---- act ----

    def _limited(self, v: FloatArray, omega: FloatArray) -> tuple[FloatArray, FloatArray]:
        if self.plants.forced:  # the dynamic unicycle's (v, omega) are its state, not inputs
            return v, omega
        return self.limits.apply(v, omega)

    def inputs(self, obs: Observation, nbrs: Neighbours) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        v, omega, _, _ = self._laws(obs, nbrs, steer=True)
        return (v, omega, *self._limited(v, omega))

    def act_speed(self, obs: Observation, nbrs: Neighbours) -> SpeedStage:
        v, _, _, _ = self._laws(obs, nbrs, steer=False)
        v_app = v if self.plants.forced else np.clip(v, -self.limits.v_max_m_s, self.limits.v_max_m_s)
        return SpeedStage(v, v_app, world_error_rate(obs.q[:, 2], obs.theta_e, obs.v_d, v_app))

    def _plant_inputs(
        self, obs: Observation, force: FloatArray, torque: FloatArray, dt: float
    ) -> tuple[FloatArray, FloatArray]:
        """A force-driven batch's (F, tau), the halted robots' replaced by their plants' halt."""
        halted = self.failed_at <= obs.t
        if not halted.any():
            return force, torque
        state = obs.state if obs.state is not None else obs.q
        h1, h2 = halt_inputs(self.plants, state, dt)
        return np.where(halted, h1, force), np.where(halted, h2, torque)

    def act(
        self, obs: Observation, nbrs: Neighbours, dt: float, sensed: Sensed | None = None, predict: bool = True
    ) -> Commands:
        v, omega, force, torque = self._laws(obs, nbrs, steer=True)
        v_app, w_app = self._limited(v, omega)
        outcome: SafetyOutcome | None = None
        if self.safety is not None:
            f = self.filtered(obs.q, v_app, w_app, dt, sensed)
            v_app, w_app, outcome = f.v, f.omega, f.outcome
        forced = self.plants.forced
        if forced:
            force, torque = self._plant_inputs(obs, force, torque, dt)
        u1, u2 = (force, torque) if forced else (v_app, w_app)
        state = obs.state if obs.state is not None else obs.q
        nxt = plant_step(self.plants, state, u1, u2, dt).state if predict else None
        return Commands(v, omega, v_app, w_app, nxt, force if forced else None, torque if forced else None, outcome)

    def state_rate(self, obs: Observation, nbrs: Neighbours) -> FloatArray:
        v, omega, force, torque = self._laws(obs, nbrs, steer=True)
        v_app, w_app = self._limited(v, omega)
        u1, u2 = (force, torque) if self.plants.forced else (v_app, w_app)
        state = obs.state if obs.state is not None else obs.q
        return plant_rate(self.plants, state, u1, u2)


__all__ = ["ExtraGains", "FullDesired", "GeneralCore", "LawFailure", "robot_frame"]
