"""The tick of the Chapter 3 and Chapter 5 laws and of mixed formations: FormationCore's calls, any law.

GeneralCore is a FormationCore (swarm.core.step: observe, act, act_speed, state_rate, all_visible,
desired, everyone), built by Scenario.core for every formation that is not "Chapter 4 laws on
kinematic unicycles" (that one keeps FormationCore's own path). Its B robots may run different
laws on different plants (swarm.core.plants); each law runs vectorised over the robots that use it:

- Chapter 4 laws: as in FormationCore, on the world-frame errors e_j.
- cascade-kinematic (3.7), cascade-saturated (3.38): robot-frame errors (3.5) of every robot,
  each rotated by its own heading: robot b's own from (e_b, theta_b), a neighbour's from the
  (e_j, theta_j) it published (Neighbours.theta); gains c = (c^xe, c^ye, c^theta) and
  c~_ij = (c_ij^xsigma, c_ij^ysigma, c_ij^theta) from the scenario's gains.
- cascade-dynamic (3.28): also the measured (v, omega) in the state, the reference accelerations
  (Observation.dv_d, domega_d) and the neighbours' robot-frame error rates (Neighbours.error_rate,
  published from Observation.error_rate); it commands (F, tau) (Commands.force, torque).
- carlike-backstepping / -pure-coordination (5.19), (5.36): world-frame errors; gains c_i^e,
  c_ij scalar (the scenario's isotropic c^e = (c, c), c^sigma = (c, c)), c_i^theta, c_i^z; the
  steering rate needs the neighbours' e_j' of the same instant: a second exchange (act_speed,
  then Neighbours.with_e_rate; see swarm.core.step). Every robot of a formation with car-likes
  takes part in it (a Chapter 4 unicycle publishes its e_j' too), so `exchanges` is the
  formation's, not the batch's.

Desired states: the car-likes' are (5.3)-(5.4) (forward heading; v^d' and theta^d'' from the same
analytic derivatives), the others' (4.2), (3.4); the dynamic law's accelerations come from
swarm.core.laws.chapter3.reference_rates.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm.core.errors import heading_error, tracking_error
from swarm.core.feedforward import FullDesired, full_desired, robot_frame
from swarm.core.gains import FormationGains
from swarm.core.geometry import FloatArray
from swarm.core.graph import BoolArray
from swarm.core.laws import LawConfig, LocalGains, LocalInputs
from swarm.core.laws.chapter3 import (
    CascadeGains,
    CascadeInputs,
    DynamicGains,
    DynamicInputs,
    dynamic_cascade,
    error_rates,
    kinematic_cascade,
    saturated_cascade,
)
from swarm.core.laws.chapter5 import (
    CarLikeGains,
    CarLikeInputs,
    backstepping_error,
    speed_law,
    steering_law,
)
from swarm.core.laws.chapter5.backstepping import world_error_rate
from swarm.core.plant import ActuatorLimits
from swarm.core.plants import PlantRows
from swarm.core.plants import rate as plant_rate
from swarm.core.plants import step as plant_step
from swarm.core.reference import DesiredStates, HeadingMode, Shape, Trajectory
from swarm.core.safety import SafetyConfig
from swarm.core.step import Commands, FormationCore, Neighbours, Observation, SafetyOutcome, Sensed, SpeedStage

IntArray = NDArray[np.int64]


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


class GeneralCore(FormationCore):
    """The laws `laws` (one per robot of the batch) on the plants `plants`, B robots (0-based indices)."""

    def __init__(
        self,
        laws: Sequence[LawConfig],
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
        super().__init__(laws[0], trajectory, shape, heading, gains, limits, indices, safety)
        if len(laws) != self.size or plants.size != self.size:
            raise ValueError(f"{len(laws)} laws and {plants.size} plants for {self.size} robots")
        self.laws = list(laws)
        self.plants = plants
        self.exchanges = exchanges
        idx = self.indices
        self.c_z, self.c_vx = extra.c_z[idx].copy(), extra.c_vx[idx].copy()
        self.c_vv, self.c_omega = extra.c_vv[idx].copy(), extra.c_omega[idx].copy()
        groups: dict[LawConfig, list[int]] = {}
        for b, law in enumerate(laws):
            groups.setdefault(law, []).append(b)
        self.groups = [(law, np.asarray(rows, dtype=np.int64)) for law, rows in groups.items()]
        self._car = np.flatnonzero(plants.carlike)
        self._dyn = np.flatnonzero(plants.dynamic)
        self._other = np.setdiff1d(np.arange(self.size), self._car)
        # The sub-shapes once (the reversible heading's branch table is cached per shape object).
        self._shape_other, self._shape_car, self._shape_dyn = (
            self.shape.robots(r.tolist()) if r.size else self.shape for r in (self._other, self._car, self._dyn)
        )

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
        if self._dyn.size:
            err = robot_frame(e, theta_e, pose[:, 2])
            rates = error_rates(err, state[:, 3], state[:, 4], d.v[k], d.omega[k])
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

    # ---- act ----

    def _laws(self, obs: Observation, nbrs: Neighbours, steer: bool) -> tuple[FloatArray, ...]:
        """(v, omega, force, torque) of every robot; force/torque NaN except for dynamic robots.
        `steer` False: the speed stage (car-likes' omega is not computed)."""
        b = self.size
        v, omega = np.zeros(b), np.zeros(b)
        force, torque = np.full(b, np.nan), np.full(b, np.nan)
        g = self.gains_for(nbrs)
        state = obs.state if obs.state is not None else obs.q
        for law, r in self.groups:
            if law.chapter == 4:
                v[r], omega[r] = law(self._local(obs, nbrs, r), _rows(g, r))
            elif law.chapter == 3:
                v[r], omega[r], force[r], torque[r] = self._cascade(law, obs, nbrs, g, r, state)
            else:
                x, cg = self._carlike_inputs(law, obs, nbrs, g, r, state, steer)
                v[r], omega[r] = self._carlike(x, cg, steer)
        return v, omega, force, torque

    def _local(self, obs: Observation, nbrs: Neighbours, r: IntArray) -> LocalInputs:
        return LocalInputs(
            obs.q[r, 2], obs.e[r], obs.theta_e[r], obs.v_d[r], obs.omega_d[r], nbrs.e[r], nbrs.theta_e[r]
        )

    def _cascade(
        self, law: LawConfig, obs: Observation, nbrs: Neighbours, g: LocalGains, r: IntArray, state: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        if nbrs.theta is None:
            raise ValueError(
                f"law {law.name!r} couples robot-frame errors: the neighbours' headings are needed "
                "(Neighbours.from_lists(rows, theta=...))"
            )
        own = robot_frame(obs.e[r], obs.theta_e[r], obs.q[r, 2])
        nbr = robot_frame(nbrs.e[r], nbrs.theta_e[r], nbrs.theta[r])
        x = CascadeInputs(own, obs.v_d[r], obs.omega_d[r], nbr)
        c = np.column_stack((self.c_e[r], self.c_theta[r]))
        cg = CascadeGains(c, np.concatenate((g.c_sigma[r], g.c_theta_pair[r][..., None]), axis=-1))
        nan = np.full(r.size, np.nan)
        if law.name == "cascade-kinematic":
            return (*kinematic_cascade(x, cg), nan, nan)
        if law.name == "cascade-saturated":
            assert law.alpha is not None and law.gamma is not None
            return (*saturated_cascade(x, cg, law.alpha, law.gamma), nan, nan)
        if nbrs.error_rate is None or obs.dv_d is None or obs.domega_d is None:
            raise ValueError(
                "law 'cascade-dynamic' needs the neighbours' error rates (Neighbours.from_lists(rows, theta=..., "
                "error_rate=...), from their Observation.error_rate) and this core's desired accelerations"
            )
        v, w = state[r, 3], state[r, 4]
        dx = DynamicInputs(x, v, w, obs.dv_d[r], obs.domega_d[r], nbrs.error_rate[r])
        dg = DynamicGains(cg, self.c_vx[r], self.c_vv[r], self.c_omega[r])
        force, torque = dynamic_cascade(dx, dg, self.plants.bodies(r))
        return v.copy(), w.copy(), force, torque

    def _carlike(self, x: CarLikeInputs, cg: CarLikeGains, steer: bool) -> tuple[FloatArray, FloatArray]:
        """(v, omega) of (5.19), (5.36) for the inputs of `_carlike_inputs`; omega NaN unless `steer`."""
        v = speed_law(x, cg)
        if not steer:
            return v, np.full(v.size, np.nan)
        v_app = np.clip(v, -self.limits.v_max_m_s, self.limits.v_max_m_s)  # what the plant will drive
        return v, steering_law(x, cg, v_app).omega

    def backstepping_errors(self, obs: Observation, nbrs: Neighbours) -> FloatArray:
        """z_i = l mubar_i - v_i tan(phi_i) of (5.30) for the car-likes (NaN for the other robots):
        the terms the Lyapunov functions of Chapter 5 and of mixed formations add (docs/theory.md §8)."""
        z = np.full(self.size, np.nan)
        g = self.gains_for(nbrs)
        state = obs.state if obs.state is not None else obs.q
        for law, r in self.groups:
            if law.chapter == 5:
                x, cg = self._carlike_inputs(law, obs, nbrs, g, r, state, steer=False)
                v = np.clip(speed_law(x, cg), -self.limits.v_max_m_s, self.limits.v_max_m_s)
                z[r] = backstepping_error(x, cg, v)
        return z

    def _carlike_inputs(
        self,
        law: LawConfig,
        obs: Observation,
        nbrs: Neighbours,
        g: LocalGains,
        r: IntArray,
        state: FloatArray,
        steer: bool,
    ) -> tuple[CarLikeInputs, CarLikeGains]:
        """The car-likes' (5.19) inputs and gains; with `steer`, also the neighbours' e_j' that (5.35) needs."""
        e_rate = None
        if steer:
            if nbrs.e_rate is None:
                raise ValueError(
                    f"law {law.name!r}: the steering law (5.35) needs the neighbours' error rates e_j' of the same "
                    "instant: act_speed first, publish its e_rate, then act on nbrs.with_e_rate(...)"
                )
            e_rate = nbrs.e_rate[r]
        assert law.chi is not None and obs.dv_d is not None and obs.domega_d is not None
        x = CarLikeInputs(
            obs.q[r, 2],
            state[r, 3],
            obs.e[r],
            obs.theta_e[r],
            obs.v_d[r],
            obs.dv_d[r],
            obs.omega_d[r],
            obs.domega_d[r],
            nbrs.e[r],
            e_rate,
        )
        cg = CarLikeGains(
            self.c_e[r, 0], self.c_theta[r], self.c_z[r], g.c_sigma[r][..., 0], self.plants.wheelbase_m[r], law.chi
        )
        return x, cg

    def _limited(self, v: FloatArray, omega: FloatArray) -> tuple[FloatArray, FloatArray]:
        if self._dyn.size:  # the dynamic unicycle's (v, omega) are its state, not inputs
            return v, omega
        return self.limits.apply(v, omega)

    def inputs(self, obs: Observation, nbrs: Neighbours) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        v, omega, _, _ = self._laws(obs, nbrs, steer=True)
        return (v, omega, *self._limited(v, omega))

    def act_speed(self, obs: Observation, nbrs: Neighbours) -> SpeedStage:
        v, _, _, _ = self._laws(obs, nbrs, steer=False)
        v_app = v if self._dyn.size else np.clip(v, -self.limits.v_max_m_s, self.limits.v_max_m_s)
        return SpeedStage(v, v_app, world_error_rate(obs.q[:, 2], obs.theta_e, obs.v_d, v_app))

    def act(
        self, obs: Observation, nbrs: Neighbours, dt: float, sensed: Sensed | None = None, predict: bool = True
    ) -> Commands:
        v, omega, force, torque = self._laws(obs, nbrs, steer=True)
        v_app, w_app = self._limited(v, omega)
        outcome: SafetyOutcome | None = None
        if self.safety is not None:
            f = self.filtered(obs.q, v_app, w_app, dt, sensed)
            v_app, w_app, outcome = f.v, f.omega, f.outcome
        dyn = bool(self._dyn.size)
        u1, u2 = (force, torque) if dyn else (v_app, w_app)
        state = obs.state if obs.state is not None else obs.q
        nxt = plant_step(self.plants, state, u1, u2, dt).state if predict else None
        return Commands(v, omega, v_app, w_app, nxt, force if dyn else None, torque if dyn else None, outcome)

    def state_rate(self, obs: Observation, nbrs: Neighbours) -> FloatArray:
        v, omega, force, torque = self._laws(obs, nbrs, steer=True)
        v_app, w_app = self._limited(v, omega)
        u1, u2 = (force, torque) if self._dyn.size else (v_app, w_app)
        state = obs.state if obs.state is not None else obs.q
        return plant_rate(self.plants, state, u1, u2)


def _rows(g: LocalGains, r: IntArray) -> LocalGains:
    return LocalGains(g.c_e[r], g.c_theta[r], g.c_sigma[r], g.c_theta_pair[r])


__all__ = ["ExtraGains", "FullDesired", "GeneralCore", "robot_frame"]
