"""A distributed safety filter: each robot corrects its own (v, omega) from its neighbours' positions.

Not in the thesis: Section 6.5 and Chapter 7 (item 1) leave collision avoidance for unicycles
open. This is a discrete-time control-barrier-function (CBF) filter in the spirit of Ames et
al. (2019, "Control barrier functions: theory and applications"), applied by every robot to its
own input after the formation law and the actuator limits, before the plant. It is pure numpy,
vectorised over B robots with K neighbour slots each; nothing here knows of messages or clocks.

What a robot uses
-----------------
Its own pose q_i = (x_i, y_i, theta_i) and, for each neighbour slot, the neighbour's last
*published position* c_j = (x_j, y_j) (its axle centre) and, optionally, that sample's age
tau_j >= 0. Not the neighbour's heading, velocity or input, although AgentState publishes
them: they are stale by the time they are used and a neighbour may change its input by anything
within its limits, so every neighbour is taken to move in any direction at any speed up to
v_o = config.neighbour_speed_m_s (default: the own v_max, i.e. identical robots). Neighbours that
are masked out or farther than the sensing radius R_s from the robot's axle centre are ignored.

The look-ahead point and the barrier
------------------------------------
p_i = c_i + a (cos theta_i, sin theta_i), a > 0. With u = (v, a omega) (the body-frame velocity
of p_i), dp_i/dt = R(theta_i) u: the map from the inputs to p_i's velocity is invertible, so
p_i is fully actuated (the axle centre is not: it cannot move sideways). With
D = d_s + a and r_ij = |p_i - c_j| the barrier of slot j is

    h_ij = r_ij - D - v_o tau_j            (>= 0: safe for the position the neighbour may have now).

The constraint: a half-plane in u
---------------------------------
With n_ij = (p_i - c_j) / r_ij and g_ij = R(theta_i)^T n_ij = (n . e_theta, n . e_perp), a unit
vector, the robot requires of its held input u over the coming period dt

    g_ij . u  >=  b_ij = v_o + eps / dt - gamma h_ij / dt,        0 < gamma <= 1,
    eps = omega_max dt^2 sqrt(v_max^2 + a^2 omega_max^2) / 2       (sampling margin),

and, from the actuator limits (3.35), |u_1| <= v_max, |u_2| <= a omega_max: a box.

Why this is safe in sampled time (the discrete-time barrier condition)
----------------------------------------------------------------------
With (v, omega) held over [t_k, t_k + dt] (the exact step of swarm.core.plant), theta turns at
omega and dp/dt = R(theta_k + omega s) u, so p(t_k + s) = p_k + s R(theta_k) u + rho(s) with
|rho(s)| <= |omega| |u| s^2 / 2 <= eps s^2 / dt^2 (|R(phi) - I| = 2 |sin(phi/2)| <= |phi|). The
neighbour is within v_o (tau_j + s) of c_j. Projecting on n_ij,

    |p_i(t_k + s) - c_j(t_k + s)|  >=  r_ij + s (g_ij . u - v_o) - eps s^2/dt^2 - v_o tau_j
                                   >=  D + h_ij (1 - gamma s / dt)     for s in [0, dt]

(eps s^2/dt^2 <= eps s/dt). So, if h_ij(t_k) >= 0 and the constraint holds, the true distance
from p_i to the neighbour's true axle centre stays >= D *between* samples too, and at the next
tick h_ij(t_{k+1}) >= (1 - gamma) h_ij(t_k): the discrete-time CBF condition. This holds whether
the next tick sees the same sample (age tau + dt) or a newer one (age tau' <= tau + dt), provided
the ages are true ages (mission time minus the sender's stamp; 0 in lockstep, where every state
is of the same tick). gamma = 1 allows the boundary to be reached in one tick; small gamma starts
braking early.

What it guarantees, what it does not
------------------------------------
- For p_i against c_j: |p_i - c_j| >= D = d_s + a at all times while every tick's filter is
  feasible and h >= 0 when the neighbour is first sensed. For the axle centres,
  |c_i - c_j| >= |p_i - c_j| - a >= d_s: that is why d_s is inflated by a. The guarantee is
  one-sided: robot i alone ensures it against any neighbour motion within v_o, so a pair is safe
  if *either* robot runs a feasible filter (and a robot that stopped, or runs no filter, is
  still avoided).
- A neighbour is first sensed at h >= 0 if R_s >= d_s + 2a + (v_max + v_o) dt + v_o tau_max
  (SafetyConfig.min_sensing_radius_m): between two ticks it cannot close more than that.
- Not guaranteed: feasibility. Against one neighbour the constraint can be met in the box
  whenever min(v_max, a omega_max) >= b_ij (max of g . u over the box is
  v_max |g_1| + a omega_max |g_2| >= min(v_max, a omega_max)), i.e. always once
  gamma h >= eps + dt (v_o - min(v_max, a omega_max)); a worst-case pursuer as fast as the robot
  (v_o = v_max) can corner it at h -> 0, and several neighbours can box it in. When infeasible
  the filter returns, among its candidates in the box, the one of least worst violation and says
  so (`feasible` False); nothing is then guaranteed.
- Not guaranteed: progress. Robots can stop facing each other (deadlock), and the worst-case
  neighbour speed keeps them apart even when all stand still: at rest the constraint needs
  h >= (v_o dt + eps) / gamma, and a robot following a neighbour at speed v needs
  h >= ((v_o + v) dt + eps) / gamma. Formation spacings closer than that put the filter in
  permanent conflict with the law, and while it acts the law's Lyapunov decrease is lost.
- Perturbations that displace robots (teleports) and poses or ages that are wrong are outside
  the argument.

Why the result is the QP's solution
-----------------------------------
The filter solves, per robot, min |u - u_0|^2 (= (v - v_0)^2 + a^2 (omega - omega_0)^2, the
change of p_i's velocity) over the convex polygon cut from the box by the K half-planes. The
cost is strictly convex, so the minimiser u* is unique; by the KKT conditions it minimises the
cost on the affine set of its active constraints, which in the plane is the whole plane (u* = u_0),
a line (u* = projection of u_0 onto it) or a point (the intersection of two active lines with
independent normals). So u* is among these candidates: u_0, its projections onto each of the
K + 4 lines, and the intersections of each pair; every feasible candidate costs at least as much
as u*, so the cheapest feasible candidate is u*: the exact solution, with no iterations
(O((K + 4)^2) candidates per robot, enumerated only for the robots whose u_0 is not already safe).
If u_0 is feasible (within FEASIBILITY_TOL) and within the limits it is returned bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm.core.geometry import FloatArray
from swarm.core.plant import ActuatorLimits

BoolArray = NDArray[np.bool_]

#: A candidate counts as meeting a constraint if its slack g . u - b is at least -FEASIBILITY_TOL (m/s).
FEASIBILITY_TOL = 1e-12

#: Pairs of constraint lines whose normals are closer to parallel than this are not intersected.
_PARALLEL = 1e-12


@dataclass(frozen=True)
class SafetyConfig:
    """The filter's parameters (SI units): d_s between axle centres, R_s, gamma, the look-ahead a."""

    safety_distance_m: float  # d_s: axle centre to axle centre
    sensing_radius_m: float  # R_s: neighbours farther than this from the axle centre are ignored
    gamma: float = 0.5  # in (0, 1]: h_{k+1} >= (1 - gamma) h_k
    lookahead_m: float = 0.05  # a > 0
    neighbour_speed_m_s: float | None = None  # v_o: bound on any neighbour's speed; None = own v_max

    def __post_init__(self) -> None:
        if not (self.safety_distance_m >= 0 and math.isfinite(self.safety_distance_m)):
            raise ValueError(f"safety distance must be finite and >= 0, got {self.safety_distance_m}")
        if not self.sensing_radius_m > 0:
            raise ValueError(f"sensing radius must be > 0, got {self.sensing_radius_m}")
        if not 0 < self.gamma <= 1:
            raise ValueError(f"gamma must lie in (0, 1], got {self.gamma}")
        if not (self.lookahead_m > 0 and math.isfinite(self.lookahead_m)):
            raise ValueError(f"look-ahead must be finite and > 0, got {self.lookahead_m}")
        vo = self.neighbour_speed_m_s
        if vo is not None and not (vo >= 0 and math.isfinite(vo)):
            raise ValueError(f"neighbour speed must be finite and >= 0, got {vo}")

    @property
    def barrier_distance_m(self) -> float:
        """D = d_s + a: the distance kept between the look-ahead point and a neighbour's axle centre."""
        return self.safety_distance_m + self.lookahead_m

    def neighbour_speed(self, limits: ActuatorLimits) -> float:
        """v_o: the configured bound, else the robot's own v_max."""
        return limits.v_max_m_s if self.neighbour_speed_m_s is None else self.neighbour_speed_m_s

    def sampling_margin_m(self, limits: ActuatorLimits, dt: float) -> float:
        """eps = omega_max dt^2 sqrt(v_max^2 + a^2 omega_max^2) / 2: how far p leaves its straight line in dt."""
        _check_limits(limits)
        w, v, a = limits.omega_max_rad_s, limits.v_max_m_s, self.lookahead_m
        return 0.5 * w * dt * dt * math.hypot(v, a * w)

    def min_sensing_radius_m(self, limits: ActuatorLimits, dt: float, max_age_s: float = 0.0) -> float:
        """Smallest R_s at which a neighbour is always first sensed with h >= 0:
        d_s + 2a + (v_max + v_o) dt + v_o tau_max."""
        vo = self.neighbour_speed(limits)
        return self.safety_distance_m + 2 * self.lookahead_m + (limits.v_max_m_s + vo) * dt + vo * max_age_s


class Barrier(NamedTuple):
    """Each slot's barrier and half-plane g . u >= b in u = (v, a omega); unsensed slots have h = inf."""

    h: FloatArray  # (B, K) m
    g: FloatArray  # (B, K, 2) unit normals
    b: FloatArray  # (B, K) m/s
    sensed: BoolArray  # (B, K)


class SafeInputs(NamedTuple):
    """The filter's output per robot (all (B,))."""

    v: FloatArray
    omega: FloatArray
    active: BoolArray  # the command was changed
    feasible: BoolArray  # every sensed constraint is met (within FEASIBILITY_TOL)
    h_min: FloatArray  # smallest barrier over the sensed neighbours (inf if none), m


def _check_limits(limits: ActuatorLimits) -> None:
    if not (math.isfinite(limits.v_max_m_s) and math.isfinite(limits.omega_max_rad_s)):
        raise ValueError("the safety filter needs finite actuator limits (v_max, omega_max)")


def lookahead_point(q: ArrayLike, a: float) -> FloatArray:
    """p = (x + a cos theta, y + a sin theta) of poses (..., 3)."""
    q = np.asarray(q, dtype=float)
    return q[..., :2] + a * np.stack((np.cos(q[..., 2]), np.sin(q[..., 2])), axis=-1)


def barrier(
    q: ArrayLike,
    others_xy: ArrayLike,
    others_mask: ArrayLike,
    config: SafetyConfig,
    limits: ActuatorLimits,
    dt: float,
    others_age: ArrayLike | None = None,
) -> Barrier:
    """h_ij, g_ij and b_ij (module docstring) of robots q (B, 3) against their slots (B, K, 2)."""
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt}")
    _check_limits(limits)
    q = np.asarray(q, dtype=float).reshape(-1, 3)
    c = np.asarray(others_xy, dtype=float).reshape(q.shape[0], -1, 2)
    mask = np.asarray(others_mask, dtype=bool).reshape(c.shape[:2])
    age = (
        np.zeros(mask.shape) if others_age is None else np.broadcast_to(np.asarray(others_age, dtype=float), mask.shape)
    )
    vo = config.neighbour_speed(limits)
    eps = config.sampling_margin_m(limits, dt)

    heading = np.stack((np.cos(q[:, 2]), np.sin(q[:, 2])), axis=-1)  # (B, 2)
    p = q[:, :2] + config.lookahead_m * heading
    sensed = mask & (np.linalg.norm(q[:, None, :2] - c, axis=-1) <= config.sensing_radius_m)
    diff = p[:, None, :] - c  # (B, K, 2)
    r = np.linalg.norm(diff, axis=-1)
    # n = (p - c)/r; at r = 0 (p on the neighbour) back away: n = -e_theta.
    tiny = r < 1e-12
    n = np.where(tiny[..., None], -heading[:, None, :], diff / np.where(tiny, 1.0, r)[..., None])
    g = np.stack(
        (
            n[..., 0] * heading[:, None, 0] + n[..., 1] * heading[:, None, 1],  # n . e_theta
            -n[..., 0] * heading[:, None, 1] + n[..., 1] * heading[:, None, 0],  # n . e_perp
        ),
        axis=-1,
    )
    h = np.where(sensed, r - config.barrier_distance_m - vo * age, np.inf)
    b = np.where(sensed, vo + eps / dt - config.gamma * h / dt, -np.inf)
    return Barrier(h, g, b, sensed)


def safe_inputs(
    q: ArrayLike,
    v: ArrayLike,
    omega: ArrayLike,
    others_xy: ArrayLike,
    others_mask: ArrayLike,
    config: SafetyConfig,
    limits: ActuatorLimits,
    dt: float,
    others_age: ArrayLike | None = None,
) -> SafeInputs:
    """The filtered (v, omega) of B robots: the closest command (in p's velocity) meeting every sensed
    neighbour's half-plane and the actuator box; (v, omega) should already be limited (else the box
    clips them too). q (B, 3); v, omega (B,); others_xy (B, K, 2) the neighbours' last published
    positions, others_mask (B, K) which slots hold one, others_age (B, K) their ages in s (0 if None)."""
    q = np.asarray(q, dtype=float).reshape(-1, 3)
    nb = q.shape[0]
    v0 = np.broadcast_to(np.asarray(v, dtype=float), (nb,))
    w0 = np.broadcast_to(np.asarray(omega, dtype=float), (nb,))
    bar = barrier(q, others_xy, others_mask, config, limits, dt, others_age)
    a = config.lookahead_m
    vmax, wmax = limits.v_max_m_s, limits.omega_max_rad_s
    u0 = np.stack((v0, a * w0), axis=-1)  # (B, 2)
    g = np.where(bar.sensed[..., None], bar.g, 0.0)
    slack0 = np.where(bar.sensed, np.einsum("bki,bi->bk", g, u0) - np.where(bar.sensed, bar.b, 0.0), np.inf)
    # u0 itself when it is safe and within the limits (the QP's solution, cost 0): bit for bit.
    unchanged = np.all(slack0 >= -FEASIBILITY_TOL, axis=1) & (np.abs(v0) <= vmax) & (np.abs(w0) <= wmax)
    v_out, w_out, feasible = v0.copy(), w0.copy(), np.ones(nb, dtype=bool)
    todo = np.flatnonzero(~unchanged)
    if todo.size:
        u, ok = _solve(u0[todo], g[todo], bar.b[todo], bar.sensed[todo], np.array([vmax, a * wmax]))
        v_out[todo] = np.clip(u[:, 0], -vmax, vmax)
        w_out[todo] = np.clip(u[:, 1] / a, -wmax, wmax)
        feasible[todo] = ok
    h_min = np.min(bar.h, axis=1, initial=np.inf)
    return SafeInputs(v_out, w_out, ~unchanged, feasible, h_min)


def _solve(
    u0: FloatArray, g_nbr: FloatArray, b_nbr: FloatArray, sensed: BoolArray, box: FloatArray
) -> tuple[FloatArray, BoolArray]:
    """min |u - u0|^2 s.t. g . u >= b (sensed slots) and |u| <= box, by enumerating the candidates (module
    docstring); rows without a feasible point get the best effort. Returns u (R, 2) and feasibility (R,)."""
    nr = u0.shape[0]
    # All constraints g . u >= b: the K neighbours' (unsensed ones unused) and the box's 4.
    box_g = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    g = np.concatenate((g_nbr, np.broadcast_to(box_g, (nr, 4, 2))), axis=1)
    used = np.concatenate((sensed, np.ones((nr, 4), dtype=bool)), axis=1)  # (R, M)
    bf = np.concatenate((np.where(sensed, b_nbr, 0.0), np.broadcast_to(-np.repeat(box, 2), (nr, 4))), axis=1)
    k = sensed.shape[1]

    # Candidates: u0, its projection on every line, every intersection of two lines.
    proj = u0[:, None, :] + (bf - np.einsum("rmi,ri->rm", g, u0))[..., None] * g  # unit normals
    gi, gj = g[:, :, None, :], g[:, None, :, :]
    det = gi[..., 0] * gj[..., 1] - gi[..., 1] * gj[..., 0]  # (R, M, M)
    independent = (np.abs(det) > _PARALLEL) & used[:, :, None] & used[:, None, :]
    sdet = np.where(independent, det, 1.0)
    bi, bj = bf[:, :, None], bf[:, None, :]
    cross = np.stack(((bi * gj[..., 1] - bj * gi[..., 1]) / sdet, (gi[..., 0] * bj - gj[..., 0] * bi) / sdet), axis=-1)
    m = g.shape[1]
    upper = np.triu(np.ones((m, m), dtype=bool), 1)
    cand = np.concatenate((u0[:, None, :], proj, cross[:, upper]), axis=1)  # (R, C, 2)
    cand_ok = np.concatenate((np.ones((nr, 1), dtype=bool), used, independent[:, upper]), axis=1)

    def slack(u: FloatArray) -> FloatArray:
        """(R, C, M) g . u - b, +inf for unused constraints."""
        return np.where(used[:, None, :], np.einsum("rmi,rci->rcm", g, u) - bf[:, None, :], np.inf)

    feasible_c = cand_ok & np.all(slack(cand) >= -FEASIBILITY_TOL, axis=-1)
    cost = np.sum((cand - u0[:, None, :]) ** 2, axis=-1)
    best = np.argmin(np.where(feasible_c, cost, np.inf), axis=1)
    feasible = np.any(feasible_c, axis=1)

    # Infeasible: best effort among the candidates clipped to the box, least worst violation first.
    clipped = np.clip(cand, -box, box)
    worst = np.min(slack(clipped)[..., :k], axis=-1, initial=np.inf)  # (R, C)
    worst = np.where(cand_ok, worst, -np.inf)
    ccost = np.sum((clipped - u0[:, None, :]) ** 2, axis=-1)
    top = worst >= np.max(worst, axis=1, keepdims=True) - FEASIBILITY_TOL
    fallback = np.argmin(np.where(top, ccost, np.inf), axis=1)

    rows = np.arange(nr)
    return np.where(feasible[:, None], cand[rows, best], clipped[rows, fallback]), feasible


__all__ = [
    "FEASIBILITY_TOL",
    "Barrier",
    "SafeInputs",
    "SafetyConfig",
    "barrier",
    "lookahead_point",
    "safe_inputs",
]
