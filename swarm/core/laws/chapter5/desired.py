"""Desired car-like states (5.3)-(5.4): positions, headings, speeds, steering angles and rates.

(5.3): p_i^d = p_vc^d + R(theta_vc^d) l_i^d, theta_i^d the direction of p_i^d' (the nonholonomic
constraint; the thesis prints it as x' sin theta + y' cos theta = 0, it is (2.17),
x' sin theta - y' cos theta = 0), v_i^d = |p_i^d'| (5.4). Then from theta' = (v / l) tan phi of (5.1):

    phi_i^d = atan(l kappa_i^d),    kappa_i^d = theta_i^d' / v_i^d = (y'' x' - x'' y') / |p'|^3,

the steering angle that keeps robot i on its desired path. The thesis prints
phi_i^d = atan(l_iy^d / l_ix^d) (the direction of the shape vector), which is not a steering
angle of the desired path at all (with it the feedforward would not reproduce the path); swarm
takes the one the model (5.1) requires. omega_i^d is its rate, the steering rate of (5.4):

    omega_i^d = l ((y''' x' - x''' y') |p'|^2 - 3 (x' x'' + y' y'') (y'' x' - x'' y'))
                / (|p'|^-1 (|p'|^6 + l^2 (y'' x' - x'' y')^2)),

which is (5.4) with the third derivatives that the printed text lost (it shows the second
derivatives in the first product and (y' x' - x' y'), identically 0, in the second; (5.2)'s
denominator has the same misprint). It is evaluated in the equivalent form
omega^d = l v (theta'' - theta' v'/v) / (v^2 + l^2 theta'^2) from exact derivatives.

Everything is analytic: the virtual centre's path derivatives up to the fourth (the third of
theta_vc^d) and the shape's up to the third, combined by Leibniz's rule in complex form
(p = x + i y, R(theta) l = e^{i theta} l). Heading is "forward" only: Theorem 5.2.1 needs
v_i^d > 0, which the conditions check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm.core.geometry import FloatArray
from swarm.core.reference.shape import ConstantShape, SinusoidalShape
from swarm.core.reference.trajectory import Circle, Line, Piecewise, Sinusoid

ComplexArray = NDArray[np.complex128]


@dataclass(frozen=True)
class CarLikeDesiredStates:
    """Desired car-like states at times t: p and its derivatives (T, N, 2); the rest (T, N).

    theta: theta_i^d; v: v_i^d (5.4); v_rate: v_i^d'; heading_rate: theta_i^d' = (v_i^d / l) tan phi_i^d;
    heading_accel: theta_i^d''; phi: phi_i^d = atan(l kappa_i^d); steering_rate: omega_i^d (5.4).
    """

    p: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    jerk: FloatArray
    theta: FloatArray
    v: FloatArray
    v_rate: FloatArray
    heading_rate: FloatArray
    heading_accel: FloatArray
    phi: FloatArray
    steering_rate: FloatArray


def _c(xy: FloatArray) -> ComplexArray:
    return xy[..., 0] + 1j * xy[..., 1]


def path_derivatives(trajectory: Circle | Line | Sinusoid | Piecewise, t: ArrayLike) -> tuple[ComplexArray, ...]:
    """The virtual centre's p, p', p'', p''', p'''' at times t (T,), as complex numbers x + i y.

    The first three come from the trajectory's own analytic kinematics; the fourth, which the
    car-like reference needs (omega^d involves theta_vc^d'''), is added here per kind. For a
    piecewise path it holds inside segments only: the curvature, hence phi^d, jumps at its
    breakpoints (conditions.check_smooth_reference refuses such a reference).
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    k = trajectory.kinematics(t)
    p, d1, d2, d3 = (_c(a) for a in (k.p, k.dp, k.ddp, k.dddp))
    d4: ComplexArray
    if isinstance(trajectory, Circle):
        d4 = -(trajectory.rate_rad_s**2) * d2
    elif isinstance(trajectory, Line):
        d4 = np.zeros_like(d1)
    elif isinstance(trajectory, Sinusoid):
        w = trajectory.frequency_rad_s
        d4 = 1j * trajectory.amplitude_m * w**4 * np.sin(w * t + trajectory.phase_rad)
    elif isinstance(trajectory, Piecewise):
        # Constant speed V and curvature k per segment: p'''' = -V^4 k^3 n = -(|p''| / |p'|)^2 p''.
        d4 = -((np.abs(d2) / np.abs(d1)) ** 2) * d2
    else:
        raise TypeError(f"no fourth derivative for trajectory kind {type(trajectory).__name__}")
    return p, d1, d2, d3, d4


def shape_derivatives(shape: ConstantShape | SinusoidalShape, t: ArrayLike) -> tuple[ComplexArray, ...]:
    """l_i^d and its first three derivatives at times t, each (T, N) complex."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    s = shape.evaluate(t)
    ell, d1, d2 = _c(s.l), _c(s.dl), _c(s.ddl)
    if isinstance(shape, ConstantShape):
        d3 = np.zeros_like(ell)
    elif isinstance(shape, SinusoidalShape):
        w = np.broadcast_to(np.asarray(shape.frequency_rad_s, dtype=float), (shape.size,))
        d3 = -(w**2) * d1  # l''' = -w^2 l' for offset + a sin(w t + phase)
    else:
        raise TypeError(f"no third derivative for shape kind {type(shape).__name__}")
    return ell, d1, d2, d3


def _heading_derivatives(
    d1: ComplexArray, d2: ComplexArray, d3: ComplexArray, d4: ComplexArray
) -> tuple[FloatArray, ...]:
    """theta = arg p', theta', theta'', theta''' of a path, from q = p''/p' (theta' = Im q)."""
    q = d2 / d1
    r3 = d3 / d1
    return (
        np.angle(d1),
        q.imag,
        (r3 - q * q).imag,
        (d4 / d1 - 3.0 * q * r3 + 2.0 * q**3).imag,
    )


def carlike_desired_states(
    trajectory: Circle | Line | Sinusoid | Piecewise,
    shape: ConstantShape | SinusoidalShape,
    t: ArrayLike,
    wheelbase_m: float | ArrayLike,
) -> CarLikeDesiredStates:
    """(5.3) and (5.4) for every robot at times t (T,); wheelbase_m is l (scalar or per robot (N,))."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    pc, c1, c2, c3, c4 = path_derivatives(trajectory, t)
    th, w, dw, ddw = _heading_derivatives(c1, c2, c3, c4)
    ell, l1, l2, l3 = shape_derivatives(shape, t)
    # e^{i theta_vc} and its derivatives (Leibniz on e^{i theta} l).
    e0 = np.exp(1j * th)[:, None]
    e1 = 1j * w[:, None] * e0
    e2 = (1j * dw - w * w)[:, None] * e0
    e3 = (1j * ddw - 3.0 * w * dw - 1j * w**3)[:, None] * e0
    p = pc[:, None] + e0 * ell
    p1 = c1[:, None] + e1 * ell + e0 * l1
    p2 = c2[:, None] + e2 * ell + 2.0 * e1 * l1 + e0 * l2
    p3 = c3[:, None] + e3 * ell + 3.0 * e2 * l1 + 3.0 * e1 * l2 + e0 * l3
    v = np.abs(p1)
    q = p2 / p1
    heading_rate = q.imag
    heading_accel = (p3 / p1 - q * q).imag
    lw = np.asarray(wheelbase_m, dtype=float)
    phi = np.arctan2(lw * heading_rate, v)  # atan(l kappa) for v > 0; -> +-pi/2 as v -> 0
    steering_rate = lw * v * (heading_accel - heading_rate * q.real) / (v * v + (lw * heading_rate) ** 2)

    def xy(z: ComplexArray) -> FloatArray:
        return np.stack((z.real, z.imag), axis=-1)

    return CarLikeDesiredStates(
        p=xy(p),
        velocity=xy(p1),
        acceleration=xy(p2),
        jerk=xy(p3),
        theta=np.angle(p1),
        v=v,
        v_rate=v * q.real,
        heading_rate=heading_rate,
        heading_accel=heading_accel,
        phi=phi,
        steering_rate=steering_rate,
    )


def steering_rate_5_4(d1: FloatArray, d2: FloatArray, d3: FloatArray, wheelbase_m: float | FloatArray) -> FloatArray:
    """omega^d by (5.4) term by term (third derivatives restored), from p', p'', p''' (..., 2).

    For checking the implemented form; the thesis's own expression, with x' = d1[..., 0] etc.
    """
    x1, y1 = d1[..., 0], d1[..., 1]
    x2, y2 = d2[..., 0], d2[..., 1]
    x3, y3 = d3[..., 0], d3[..., 1]
    s2 = x1 * x1 + y1 * y1
    cross = y2 * x1 - x2 * y1
    num = (y3 * x1 - x3 * y1) * s2 - 3.0 * (x1 * x2 + y1 * y2) * cross
    return np.asarray(wheelbase_m) * num / (s2**-0.5 * (s2**3 + np.asarray(wheelbase_m) ** 2 * cross**2))


__all__ = [
    "CarLikeDesiredStates",
    "carlike_desired_states",
    "path_derivatives",
    "shape_derivatives",
    "steering_rate_5_4",
]
