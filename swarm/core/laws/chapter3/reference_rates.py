"""d/dt v_i^d and d/dt omega_i^d, in closed form: the reference accelerations the dynamic law (3.28) needs.

(3.28) differentiates the nominal velocities (3.22), which contain v_i^d and omega_i^d (3.4);
their rates need the desired point's third derivative, so the virtual centre's path to the
fourth and the shape to the third. Every path kind swarm has obeys p'''' = -k^2 p'' (circle:
k = its rate; sinusoid: its frequency; line: p'' = 0; piecewise lines and arcs: k = omega_vc^d
within a segment), and every shape l''' = -w^2 l' (constant: l' = 0), so both follow from the
derivatives the references already give. A piecewise path's omega_vc^d jumps at its breakpoints:
there v_i^d itself jumps and (3.28) would need an impulse; the values here are the segments' own.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from swarm.core.geometry import FloatArray, perp, rotate
from swarm.core.reference import Circle, ConstantShape, HeadingMode, Line, Shape, Sinusoid, Trajectory, desired_states
from swarm.core.reference.trajectory import PathDerivatives


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.sum(a * b, axis=-1)


def _fourth_derivative(traj: Trajectory, k: PathDerivatives) -> FloatArray:
    """p'''' = -k^2 p'' for every path kind (see the module docstring)."""
    rate2: float | FloatArray
    if isinstance(traj, Circle):
        rate2 = traj.rate_rad_s**2
    elif isinstance(traj, Sinusoid):
        rate2 = traj.frequency_rad_s**2
    elif isinstance(traj, Line):
        rate2 = 0.0
    else:  # lines and arcs at constant speed: rate = curvature * speed = omega_vc^d
        rate2 = (_cross(k.dp, k.ddp) / _dot(k.dp, k.dp))[..., None] ** 2
    return -rate2 * k.ddp


def _shape_third_derivative(shape: Shape, dl: FloatArray) -> FloatArray:
    if isinstance(shape, ConstantShape):
        return np.zeros_like(dl)
    w = np.broadcast_to(np.asarray(shape.frequency_rad_s, dtype=float), (shape.size,))
    return -(w**2)[:, None] * dl


def desired_accelerations(
    trajectory: Trajectory,
    shape: Shape,
    t: ArrayLike,
    heading: HeadingMode = "forward",
) -> tuple[FloatArray, FloatArray]:
    """(d/dt v_i^d, d/dt omega_i^d) at times t, each (T, N), consistent with desired_states.

    With p^d = p_vc + R(theta_vc) l, each derivative is d/dt R b = R (omega S b + b'):
    p^d' = p_vc' + R b1, b1 = omega S l + l';  p^d'' = p_vc'' + R b2, b2 = omega S b1 + b1';
    p^d''' = p_vc''' + R (omega S b2 + b2'). Then from (3.4), with Q = |p^d'|^2:
    v^d' = s (p^d' . p^d'') / sqrt(Q) (s = -1 where "reversible" drives backwards), and
    omega^d' = (p^d' x p^d''') / Q - (p^d' x p^d'') 2 (p^d' . p^d'') / Q^2.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    k = trajectory.kinematics(t)
    d4 = _fourth_derivative(trajectory, k)
    # The centre's heading rate and its first two derivatives, (3.4) on the centre: w = N / Q.
    n0, q0 = _cross(k.dp, k.ddp), _dot(k.dp, k.dp)
    n1, q1 = _cross(k.dp, k.dddp), 2.0 * _dot(k.dp, k.ddp)
    n2, q2 = _cross(k.ddp, k.dddp) + _cross(k.dp, d4), 2.0 * (_dot(k.ddp, k.ddp) + _dot(k.dp, k.dddp))
    w = n0 / q0
    dw = (n1 - w * q1) / q0
    ddw = (n2 - 2.0 * dw * q1 - w * q2) / q0
    theta = np.arctan2(k.dp[..., 1], k.dp[..., 0])[:, None]
    w, dw, ddw = w[:, None, None], dw[:, None, None], ddw[:, None, None]

    s = shape.evaluate(t)
    l, dl, ddl = s.l, s.dl, s.ddl
    dddl = _shape_third_derivative(shape, dl)
    b1 = w * perp(l) + dl
    db1 = dw * perp(l) + w * perp(dl) + ddl
    ddb1 = ddw * perp(l) + 2.0 * dw * perp(dl) + w * perp(ddl) + dddl
    b2 = w * perp(b1) + db1
    db2 = dw * perp(b1) + w * perp(db1) + ddb1
    b3 = w * perp(b2) + db2
    dp = k.dp[:, None, :] + rotate(theta, b1)
    ddp = k.ddp[:, None, :] + rotate(theta, b2)
    dddp = k.dddp[:, None, :] + rotate(theta, b3)

    q = _dot(dp, dp)
    sign = np.where(desired_states(trajectory, shape, t, heading).v < 0, -1.0, 1.0)
    dv = sign * _dot(dp, ddp) / np.sqrt(q)
    domega = _cross(dp, dddp) / q - _cross(dp, ddp) * 2.0 * _dot(dp, ddp) / q**2
    return dv, domega
