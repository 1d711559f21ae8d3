"""The desired states of a batch whose robots' laws differ (swarm.core.general): (4.2), (3.4) for
the unicycles, (5.3)-(5.4) for the car-likes, with the rates some laws need, d/dt v_i^d and
d/dt omega_i^d ((3.28) from swarm.core.laws.chapter3.reference_rates; for car-likes v_i^d' and
theta_i^d'' from the same analytic derivatives as their desired states). Every robot's columns come
from its own offset alone, so a B = 1 agent and the B = N simulator get the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm.core.geometry import FloatArray, rotate_inverse
from swarm.core.laws.chapter3 import desired_accelerations
from swarm.core.laws.chapter5 import carlike_desired_states
from swarm.core.reference import DesiredStates, HeadingMode, Shape, Trajectory, desired_states


@dataclass(frozen=True)
class FullDesired(DesiredStates):
    """DesiredStates with d/dt v_i^d and d/dt omega_i^d (T, B) (zero for robots whose law needs none)."""

    dv: FloatArray
    domega: FloatArray


def robot_frame(e: FloatArray, theta_e: FloatArray, theta: FloatArray) -> FloatArray:
    """(3.5) from world-frame errors: (R^T(theta) e, theta^e), (..., 3)."""
    return np.concatenate((rotate_inverse(theta, e), np.asarray(theta_e)[..., None]), axis=-1)


def full_desired(
    trajectory: Trajectory,
    shapes: tuple[Shape, Shape, Shape],
    rows: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]],
    heading: HeadingMode,
    wheelbase_m: FloatArray,
    times: ArrayLike,
    b: int,
) -> FullDesired:
    """FullDesired (T, B) of B robots at times (T,): `rows` = (unicycles of any kind, car-likes,
    dynamic unicycles) as batch rows with `shapes` their offsets alone (made once by the caller: the
    reversible heading's branch table is cached per shape object); wheelbase_m (B,)."""
    other, car, dyn = rows
    shape_other, shape_car, shape_dyn = shapes
    t = np.atleast_1d(np.asarray(times, dtype=float))
    p, theta = np.zeros((t.size, b, 2)), np.zeros((t.size, b))
    v, omega, dv, domega = (np.zeros((t.size, b)) for _ in range(4))
    if other.size:
        d = desired_states(trajectory, shape_other, t, heading)
        p[:, other], theta[:, other], v[:, other], omega[:, other] = d.p, d.theta, d.v, d.omega
    if car.size:
        c = carlike_desired_states(trajectory, shape_car, t, wheelbase_m[car])
        p[:, car], theta[:, car], v[:, car], omega[:, car] = c.p, c.theta, c.v, c.heading_rate
        dv[:, car], domega[:, car] = c.v_rate, c.heading_accel
    if dyn.size:
        dv[:, dyn], domega[:, dyn] = desired_accelerations(trajectory, shape_dyn, t, heading)
    return FullDesired(p, theta, v, omega, dv, domega)


__all__ = ["FullDesired", "full_desired", "robot_frame"]
