"""One control tick for a whole formation, shared by both simulator modes.

desired state -> own e_i, theta_i^e -> neighbours' errors (by the graph) -> law -> limits.
An agent does the same steps for itself (agents/robot.py) with the same law function.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swarm.errors import heading_error, tracking_error
from swarm.geometry import FloatArray
from swarm.graph import BoolArray
from swarm.laws import LawConfig, LocalGains, LocalInputs
from swarm.plant import ActuatorLimits
from swarm.scenario import FormationGains


def tick_of(t_s: float, dt_s: float) -> int:
    """Index of the first tick t_k = k dt with t_k >= t_s (robust to rounding of t_s / dt)."""
    return max(0, math.ceil(t_s / dt_s - 1e-9))


@dataclass(frozen=True)
class TickResult:
    e: FloatArray  # (N, 2)
    theta_e: FloatArray  # (N,)
    v: FloatArray  # (N,) commanded by the law, before actuator limits
    omega: FloatArray
    v_applied: FloatArray  # after limits
    omega_applied: FloatArray


def formation_gains_on(gains: FormationGains, adjacency: BoolArray) -> LocalGains:
    """Every robot's gains with all N robots as neighbour slots, non-neighbours at zero."""
    return LocalGains(
        c_e=gains.c_e,
        c_theta=gains.c_theta,
        c_sigma=gains.pair_sigma * adjacency[..., None],
        c_theta_pair=gains.pair_theta * adjacency,
    )


def formation_tick(
    law: LawConfig,
    gains: FormationGains,
    adjacency: BoolArray,
    limits: ActuatorLimits,
    q: FloatArray,
    p_d: FloatArray,
    theta_d: FloatArray,
    v_d: FloatArray,
    omega_d: FloatArray,
) -> TickResult:
    e = tracking_error(p_d, q[:, :2])
    theta_e = heading_error(theta_d, q[:, 2])
    n = q.shape[0]
    inputs = LocalInputs(
        theta=q[:, 2],
        e=e,
        theta_e=theta_e,
        v_d=v_d,
        omega_d=omega_d,
        e_nbr=np.broadcast_to(e, (n, n, 2)),
        theta_e_nbr=np.broadcast_to(theta_e, (n, n)),
    )
    v, omega = law(inputs, formation_gains_on(gains, adjacency))
    v_app, w_app = limits.apply(v, omega)
    return TickResult(e, theta_e, v, omega, v_app, w_app)
