"""The Chapter 5 backstepping formation law for car-like robots: (5.19), (5.20), (5.30), (5.35), (5.36).

Pure functions over B robots with K neighbour slots, like the Chapter 4 laws: a slot with zero
gain contributes nothing, so padding is exact. All world-frame quantities are the Chapter 4 ones
(e_i = p_i^d - p_i); the chapter's local errors follow from them:

    e_i^xy = R^T(theta_i) e_i                                                   (5.5)
    eps_ij = e_i^xy - R^T(theta_i - theta_j) e_j^xy = R^T(theta_i) (e_i - e_j)    (5.12)
    w_i    = c_i^e e_i^xy + sum_j c_ij eps_ij = R^T(theta_i) (c_i^e e_i + sum_j c_ij (e_i - e_j)),
    eta_i  = (1 0) w_i = c_i^e x_i^e + sum_j c_ij eps_ij^x                      ((5.38))

The law, for robot i (g(x) = ((cos x - 1)/x, sin x / x), evaluated stably):

    v_i      = v_i^d + chi_i(eta_i)                                                  (5.19)
    mubar_i  = theta_i^d' + v_i^d w_i . g(theta_i^e) + c_i^theta theta_i^e            (5.20)
    z_i      = l mubar_i - v_i mu_i,   mu_i = tan phi_i                              (5.30)
    xi_i     = (theta_i^e / l + l mubar_i' - v_i' mu_i + c_i^z z_i) / v_i             (5.35)
    omega_i  = cos^2(phi_i) xi_i                                                     (5.15), (5.36)

(theta_i^d' = (v_i^d / l) tan phi_i^d.) mubar_i' and v_i' are the exact time derivatives along the
closed loop, computed analytically (no differencing):

    e_i'    = p_i^d' - v_i (cos theta_i, sin theta_i)        (world; what neighbours need, below)
    w_i'    = -theta_i' S w_i + R^T(theta_i) (c_i^e e_i' + sum_j c_ij (e_i' - e_j')),   theta_i' = v_i mu_i / l
    v_i'    = v_i^d' + chi_i'(eta_i) (1 0) w_i'
    mubar_i' = theta_i^d'' + v_i^d' w_i . g + v_i^d w_i' . g + (v_i^d w_i . g'(theta_i^e) + c_i^theta) theta_i^e',
    theta_i^e' = theta_i^d' - theta_i'.

Misprints resolved (all of them are summarised in the package docstring):

- (5.30) prints z_i = v^d tan phi^d - v mu + v^d (...) g + c^theta theta^e, i.e. the last two
  terms without the factor l; with it (z_i = l mubar_i - v_i mu_i) both lines of (5.31) and (5.32)
  hold, without it neither does unless l = 1. swarm uses z_i = l mubar_i - v_i mu_i.
- (5.36) prints l mu_i' where (5.35) has l mubar_i'; omega_i = cos^2(phi_i) xi_i from (5.15).
- (5.18)-(5.21) drop a factor 2: d/dt of (5.17) is 2 sum_i [...]. (5.33) then adds (1/2) z^2 and
  (5.37) adds z^2 / l; with (5.35) as printed neither makes the cross terms theta^e z / l cancel.
  The function that does is V = (5.17) + sum_i z_i^2 (`lyapunov`), with
  V' = -2 sum_i (c_i^theta (theta_i^e)^2 + c_i^z z_i^2 + eta_i chi_i(eta_i)) <= 0 (`lyapunov_rate`),
  given c_ij = c_ji on mutual edges.
- Corollary 5.2.2 prints c_i^g > 0 for c_i^theta > 0.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from swarm.core.geometry import FloatArray, cosc, perp, rotate_inverse, sinc
from swarm.core.laws.saturation import Saturation

#: Below this |x| the series of d/dx sin(x)/x is used (truncation < 1e-20, direct form ~1e-14 above).
_DSINC_SERIES_BELOW = 0.2


def dcosc(x: ArrayLike) -> FloatArray:
    """d/dx (cos x - 1)/x = -sin(x)/x + (1/2) (sin(x/2)/(x/2))^2, free of cancellation (limit -1/2)."""
    x = np.asarray(x, dtype=float)
    return -sinc(x) + 0.5 * sinc(0.5 * x) ** 2


def dsinc(x: ArrayLike) -> FloatArray:
    """d/dx sin(x)/x = (cos x - sin(x)/x) / x, by its series near 0 (limit 0)."""
    x = np.asarray(x, dtype=float)
    small = np.abs(x) < _DSINC_SERIES_BELOW
    safe = np.where(small, 1.0, x)
    x2 = x * x
    series = x * (-1 / 3 + x2 * (1 / 30 + x2 * (-1 / 840 + x2 * (1 / 45360 - x2 / 3991680))))
    return np.where(small, series, (np.cos(safe) - sinc(safe)) / safe)


def chi_derivative(chi: Saturation, s: ArrayLike) -> FloatArray:
    """chi'(s) for the C^1 saturations (tanh, atan); (5.19) needs chi continuously differentiable."""
    s = np.asarray(s, dtype=float)
    if chi.kind == "tanh":
        return chi.bound / np.cosh(s) ** 2
    if chi.kind == "atan":
        return chi.bound * (2.0 / np.pi) / (1.0 + s * s)
    raise ValueError(f"chi must be continuously differentiable for (5.35); kind {chi.kind!r} is not")


@dataclass(frozen=True)
class CarLikeInputs:
    """What robot i knows: its state and desired state, and its neighbours' world-frame errors.

    theta, phi, theta_e (wrapped theta^d - theta): (B,); e = p^d - p: (B, 2) world;
    v_d, v_d_rate, heading_rate_d (theta^d'), heading_accel_d (theta^d''): (B,);
    e_nbr: (B, K, 2) neighbours' e_j; e_rate_nbr: (B, K, 2) neighbours' e_j' (world), which depend
    on their speeds v_j (`error_rate`): needed by the steering law only, None before it is known.
    """

    theta: FloatArray
    phi: FloatArray
    e: FloatArray
    theta_e: FloatArray
    v_d: FloatArray
    v_d_rate: FloatArray
    heading_rate_d: FloatArray
    heading_accel_d: FloatArray
    e_nbr: FloatArray
    e_rate_nbr: FloatArray | None = None


@dataclass(frozen=True)
class CarLikeGains:
    """c_i^e, c_i^theta, c_i^z, the wheelbase l: (B,); c_ij per slot: (B, K); chi_i (one for all)."""

    c_e: FloatArray
    c_theta: FloatArray
    c_z: FloatArray
    c_pair: FloatArray
    wheelbase_m: FloatArray
    chi: Saturation


@dataclass(frozen=True)
class CarLikeCommand:
    """The law's output and the terms of its derivation, all (B,) (w, w_rate: (B, 2) body frame)."""

    v: FloatArray  # (5.19)
    omega: FloatArray  # steering rate, (5.36)
    xi: FloatArray  # mu' = xi, (5.35)
    z: FloatArray  # backstepping error, (5.30)
    mu_bar: FloatArray  # virtual control, (5.20)
    mu_bar_rate: FloatArray
    v_rate: FloatArray
    eta: FloatArray
    w: FloatArray
    w_rate: FloatArray


def world_coupling(x: CarLikeInputs, g: CarLikeGains) -> FloatArray:
    """c_i^e e_i + sum_j c_ij (e_i - e_j), world frame, (B, 2)."""
    sigma = x.e[:, None, :] - x.e_nbr  # (5.11)
    return g.c_e[:, None] * x.e + np.sum(g.c_pair[..., None] * sigma, axis=1)


def epsilon(theta: ArrayLike, e: ArrayLike, e_nbr: ArrayLike) -> FloatArray:
    """eps_ij = R^T(theta_i) (e_i - e_j), (5.12), (B, K, 2)."""
    e, e_nbr = np.asarray(e, dtype=float), np.asarray(e_nbr, dtype=float)
    return rotate_inverse(np.asarray(theta, dtype=float)[:, None], e[:, None, :] - e_nbr)


def speed_law(x: CarLikeInputs, g: CarLikeGains) -> FloatArray:
    """v_i = v_i^d + chi_i(c_i^e x_i^e + sum_j c_ij eps_ij^x), (5.19)."""
    eta = rotate_inverse(x.theta, world_coupling(x, g))[:, 0]
    return x.v_d + g.chi(eta)


def world_error_rate(theta: ArrayLike, theta_e: ArrayLike, v_d: ArrayLike, v: ArrayLike) -> FloatArray:
    """e_i' = p_i^d' - v_i (cos theta_i, sin theta_i), world frame (B, 2), of any unicycle-like robot
    (kinematic unicycle or car-like) driving at v_i: p_i^d' = v_i^d (cos theta_i^d, sin theta_i^d)
    with theta_i^d = theta_i + theta_i^e (also for a reversing v_i^d < 0 with its flipped theta_i^d)."""
    theta, theta_e = np.asarray(theta, dtype=float), np.asarray(theta_e, dtype=float)
    v_d, v = np.asarray(v_d, dtype=float), np.asarray(v, dtype=float)
    th_d = theta + theta_e
    return np.stack((v_d * np.cos(th_d) - v * np.cos(theta), v_d * np.sin(th_d) - v * np.sin(theta)), axis=-1)


def error_rate(x: CarLikeInputs, v: ArrayLike) -> FloatArray:
    """e_i' = p_i^d' - v_i (cos theta_i, sin theta_i), world frame (B, 2): what robot i publishes.

    p_i^d' = v_i^d (cos theta_i^d, sin theta_i^d) with theta_i^d = theta_i + theta_i^e.
    """
    return world_error_rate(x.theta, x.theta_e, x.v_d, v)


def virtual_control(x: CarLikeInputs, g: CarLikeGains) -> FloatArray:
    """mubar_i, (5.20): theta_i^d' + v_i^d w_i . g(theta_i^e) + c_i^theta theta_i^e."""
    w = rotate_inverse(x.theta, world_coupling(x, g))
    return x.heading_rate_d + x.v_d * (w[:, 0] * cosc(x.theta_e) + w[:, 1] * sinc(x.theta_e)) + g.c_theta * x.theta_e


def backstepping_error(x: CarLikeInputs, g: CarLikeGains, v: ArrayLike | None = None) -> FloatArray:
    """z_i = l mubar_i - v_i tan(phi_i), (5.30) with the factor l the printed text drops."""
    v = speed_law(x, g) if v is None else np.asarray(v, dtype=float)
    return g.wheelbase_m * virtual_control(x, g) - v * np.tan(x.phi)


def steering_law(x: CarLikeInputs, g: CarLikeGains, v: ArrayLike | None = None) -> CarLikeCommand:
    """The steering rate omega_i of (5.35)-(5.36), given the speeds v_i of (5.19) (computed if None).

    Needs x.e_rate_nbr: the neighbours' e_j' at the same instant (`error_rate` of their v_j).
    v_i > 0 is assumed (conditions: v_i^d >= v_min > sup |chi_i|); (5.35) divides by it.
    """
    if x.e_rate_nbr is None:
        raise ValueError("the steering law (5.35) needs the neighbours' error rates e_j' (e_rate_nbr)")
    v = speed_law(x, g) if v is None else np.asarray(v, dtype=float)
    ell = g.wheelbase_m
    mu = np.tan(x.phi)
    big_w = world_coupling(x, g)
    w = rotate_inverse(x.theta, big_w)
    eta = w[:, 0]
    gx, gy = cosc(x.theta_e), sinc(x.theta_e)
    w_dot_g = w[:, 0] * gx + w[:, 1] * gy
    mu_bar = x.heading_rate_d + x.v_d * w_dot_g + g.c_theta * x.theta_e
    z = ell * mu_bar - v * mu
    # Time derivatives along the closed loop.
    theta_rate = v * mu / ell
    theta_e_rate = x.heading_rate_d - theta_rate
    e_rate = error_rate(x, v)
    big_w_rate = g.c_e[:, None] * e_rate + np.sum(g.c_pair[..., None] * (e_rate[:, None, :] - x.e_rate_nbr), axis=1)
    w_rate = rotate_inverse(x.theta, big_w_rate) - theta_rate[:, None] * perp(w)
    v_rate = x.v_d_rate + chi_derivative(g.chi, eta) * w_rate[:, 0]
    w_dot_dg = w[:, 0] * dcosc(x.theta_e) + w[:, 1] * dsinc(x.theta_e)
    mu_bar_rate = (
        x.heading_accel_d
        + x.v_d_rate * w_dot_g
        + x.v_d * (w_rate[:, 0] * gx + w_rate[:, 1] * gy)
        + (x.v_d * w_dot_dg + g.c_theta) * theta_e_rate
    )
    xi = (x.theta_e / ell + ell * mu_bar_rate - v_rate * mu + g.c_z * z) / v  # (5.35)
    omega = np.cos(x.phi) ** 2 * xi  # (5.15), (5.36)
    return CarLikeCommand(v, omega, xi, z, mu_bar, mu_bar_rate, v_rate, eta, w, w_rate)


def tracking_coordination(x: CarLikeInputs, g: CarLikeGains) -> tuple[FloatArray, FloatArray]:
    """(v_i, omega_i) of (5.19), (5.36) (Theorem 5.2.1); x.e_rate_nbr must be filled."""
    cmd = steering_law(x, g)
    return cmd.v, cmd.omega


def pure_coordination_gains(g: CarLikeGains) -> CarLikeGains:
    """The gains of Corollary 5.2.2: (5.19), (5.36) with every c_i^e = 0."""
    return replace(g, c_e=np.zeros_like(g.c_e))


def pure_coordination(x: CarLikeInputs, g: CarLikeGains) -> tuple[FloatArray, FloatArray]:
    """(v_i, omega_i) of Corollary 5.2.2: the law with c_i^e = 0 (needs a connected graph)."""
    return tracking_coordination(x, pure_coordination_gains(g))


def lyapunov(e: ArrayLike, theta_e: ArrayLike, z: ArrayLike, c_e: ArrayLike, c_pair: ArrayLike) -> float:
    """V = sum_i [c_i^e |e_i^xy|^2 + (1/2) sum_j c_ij |eps_ij|^2 + (theta_i^e)^2 + z_i^2] for a formation.

    (5.17) plus sum_i z_i^2 (see the module docstring for why not (5.33) or (5.37)); |e_i^xy| = |e_i|
    and |eps_ij| = |e_i - e_j|. e (N, 2), theta_e, z, c_e (N,), c_pair (N, N) (zero off the graph).
    """
    e = np.asarray(e, dtype=float)
    sigma2 = np.sum((e[:, None, :] - e[None, :, :]) ** 2, axis=-1)
    th, zz = np.asarray(theta_e, dtype=float), np.asarray(z, dtype=float)
    return float(
        np.sum(np.asarray(c_e) * np.sum(e * e, axis=-1))
        + 0.5 * np.sum(np.asarray(c_pair) * sigma2)
        + np.sum(th * th)
        + np.sum(zz * zz)
    )


def lyapunov_rate(cmd: CarLikeCommand, theta_e: ArrayLike, g: CarLikeGains) -> float:
    """V' = -2 sum_i (c_i^theta (theta_i^e)^2 + c_i^z z_i^2 + eta_i chi_i(eta_i)) along the closed loop."""
    th = np.asarray(theta_e, dtype=float)
    return float(-2.0 * np.sum(g.c_theta * th * th + g.c_z * cmd.z**2 + cmd.eta * g.chi(cmd.eta)))


__all__ = [
    "CarLikeCommand",
    "CarLikeGains",
    "CarLikeInputs",
    "backstepping_error",
    "chi_derivative",
    "dcosc",
    "dsinc",
    "epsilon",
    "error_rate",
    "lyapunov",
    "lyapunov_rate",
    "pure_coordination",
    "pure_coordination_gains",
    "speed_law",
    "steering_law",
    "tracking_coordination",
    "virtual_control",
    "world_error_rate",
]
