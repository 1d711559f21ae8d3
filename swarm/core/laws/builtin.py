"""The thesis's laws as Law objects (swarm.core.laws.protocol), registered in swarm.core.registry
under their LawConfig names exactly as plug-ins are. Each takes its LawConfig (its own
parameters: the saturation functions, the normaliser) and calls the chapter's functions:

- Chapter4: (4.13)-(4.14), (4.27), (4.33)-(4.34), (4.41)-(4.43), (4.62) on world-frame errors.
- CascadeKinematic (3.7), CascadeSaturated (3.38): robot-frame errors (3.5) of every robot, each
  rotated by its own heading (a neighbour's by the theta_j it published).
- CascadeDynamic (3.28): also the measured (v, omega) in the state, the desired accelerations and
  the neighbours' robot-frame error rates; returns (F, tau).
- CarLike (5.19), (5.36): the speed, then (with the neighbours' e_j' of the same tick) the
  steering rate; c_i^e, c_ij scalar (the first entries of [gains] c_e, c_sigma).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from swarm.core.dynamic_plant import RigidBodies
from swarm.core.feedforward import robot_frame
from swarm.core.geometry import FloatArray
from swarm.core.laws import LawConfig
from swarm.core.laws.chapter3 import (
    CascadeGains,
    CascadeInputs,
    DynamicGains,
    DynamicInputs,
    dynamic_cascade,
    kinematic_cascade,
    saturated_cascade,
)
from swarm.core.laws.chapter5 import CarLikeGains, CarLikeInputs, backstepping_error, speed_law, steering_law
from swarm.core.laws.protocol import LawInputs


class _Builtin:
    """A built-in law: its LawConfig is its Params."""

    Params: ClassVar[type[LawConfig]] = LawConfig
    plants: ClassVar[tuple[str, ...]] = ("unicycle",)
    reads: ClassVar[tuple[str, ...]] = ()

    def __init__(self, config: LawConfig) -> None:
        self.config = config


class Chapter4(_Builtin):
    """The Chapter 4 laws (LawConfig.__call__ picks the function by name)."""

    def __call__(self, x: LawInputs) -> tuple[FloatArray, FloatArray]:
        return self.config(x.local(), x.gains)


def _cascade(x: LawInputs, name: str) -> tuple[CascadeInputs, CascadeGains]:
    theta = x.nbrs.theta
    if theta is None:
        raise ValueError(
            f"law {name!r} couples robot-frame errors: the neighbours' headings are needed "
            "(Neighbours.from_lists(rows, theta=...))"
        )
    own = robot_frame(x.e, x.theta_e, x.theta)
    nbr = robot_frame(x.nbrs.e, x.nbrs.theta_e, theta)
    g = x.gains
    c = np.column_stack((g.c_e, g.c_theta))
    return CascadeInputs(own, x.v_d, x.omega_d, nbr), CascadeGains(
        c, np.concatenate((g.c_sigma, g.c_theta_pair[..., None]), axis=-1)
    )


class CascadeKinematic(_Builtin):
    reads = ("theta",)

    def __call__(self, x: LawInputs) -> tuple[FloatArray, FloatArray]:
        return kinematic_cascade(*_cascade(x, self.config.name))


class CascadeSaturated(_Builtin):
    reads = ("theta",)

    def __call__(self, x: LawInputs) -> tuple[FloatArray, FloatArray]:
        assert self.config.alpha is not None and self.config.gamma is not None
        return saturated_cascade(*_cascade(x, self.config.name), self.config.alpha, self.config.gamma)


class CascadeDynamic(_Builtin):
    plants = ("dynamic-unicycle",)
    reads = ("theta", "error_rate")

    def __call__(self, x: LawInputs) -> tuple[FloatArray, FloatArray]:
        cx, cg = _cascade(x, self.config.name)
        if x.nbrs.error_rate is None or x.dv_d is None or x.domega_d is None:
            raise ValueError(
                "law 'cascade-dynamic' needs the neighbours' error rates (Neighbours.from_lists(rows, theta=..., "
                "error_rate=...), from their Observation.error_rate) and this core's desired accelerations"
            )
        p = x.per_robot
        dx = DynamicInputs(cx, x.state[:, 3], x.state[:, 4], x.dv_d, x.domega_d, x.nbrs.error_rate)
        dg = DynamicGains(cg, p.c_vx, p.c_vv, p.c_omega)
        return dynamic_cascade(dx, dg, RigidBodies(p.mass_kg, p.inertia_kg_m2))


class CarLike(_Builtin):
    plants = ("carlike",)
    reads = ("e_rate",)

    def inputs(self, x: LawInputs, steer: bool) -> tuple[CarLikeInputs, CarLikeGains]:
        """The (5.19) inputs and gains; with `steer`, also the neighbours' e_j' that (5.35) needs."""
        e_rate = None
        if steer:
            if x.nbrs.e_rate is None:
                raise ValueError(
                    f"law {self.config.name!r}: the steering law (5.35) needs the neighbours' error rates e_j' of "
                    "the same instant: act_speed first, publish its e_rate, then act on nbrs.with_e_rate(...)"
                )
            e_rate = x.nbrs.e_rate
        chi = self.config.chi
        assert chi is not None and x.dv_d is not None and x.domega_d is not None
        cx = CarLikeInputs(
            x.theta, x.state[:, 3], x.e, x.theta_e, x.v_d, x.dv_d, x.omega_d, x.domega_d, x.nbrs.e, e_rate
        )
        g, p = x.gains, x.per_robot
        return cx, CarLikeGains(g.c_e[:, 0], g.c_theta, p.c_z, g.c_sigma[..., 0], p.wheelbase_m, chi)

    def __call__(self, x: LawInputs) -> tuple[FloatArray, FloatArray]:
        cx, cg = self.inputs(x, steer=not x.speed_only)
        v = speed_law(cx, cg)
        if x.speed_only:
            return v, np.full(v.size, np.nan)
        v_app = np.clip(v, -x.limits.v_max_m_s, x.limits.v_max_m_s)  # what the plant will drive
        return v, steering_law(cx, cg, v_app).omega

    def backstepping_error(self, x: LawInputs) -> FloatArray:
        """z_i of (5.30) at the speed the plant drives."""
        cx, cg = self.inputs(x, steer=False)
        v = np.clip(speed_law(cx, cg), -x.limits.v_max_m_s, x.limits.v_max_m_s)
        return backstepping_error(cx, cg, v)


#: Each built-in law's class, by LawConfig name.
BUILTIN_LAWS: dict[str, type[_Builtin]] = {
    "tracking-coordination": Chapter4,
    "angular-synchronisation": Chapter4,
    "pure-coordination": Chapter4,
    "leader-follower": Chapter4,
    "saturated": Chapter4,
    "saturated-pure-coordination": Chapter4,
    "cascade-kinematic": CascadeKinematic,
    "cascade-dynamic": CascadeDynamic,
    "cascade-saturated": CascadeSaturated,
    "carlike-backstepping": CarLike,
    "carlike-pure-coordination": CarLike,
}

__all__ = ["BUILTIN_LAWS", "CarLike", "CascadeDynamic", "CascadeKinematic", "CascadeSaturated", "Chapter4"]
