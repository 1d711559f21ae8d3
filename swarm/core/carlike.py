"""The car-like robot of Section 2.1.2 / (5.1) as a plant, integrated with a rigorous error bound.

State q = (x, y, theta, phi): the mid-point of the rear axle, the body's heading and the front
wheels' steering angle; inputs, as the thesis defines them ((2.22), (5.1)), the forward speed v
and the steering rate omega:

    x' = v cos theta,   y' = v sin theta,   theta' = (v / l) tan phi,   phi' = omega      (5.1)

with l the wheelbase ("the length of the robot"). The model is singular at phi = +-pi/2.

Integration over one period dt with (v, omega) held (zero-order hold). There is no closed form
for the position, but the rest has one, and that is used:

- phi(s) = phi_0 + omega s exactly, until it reaches the steering stop +-phi_max (below);
- theta(s) = theta_0 - (v s / l) ln(cos(phi_0 + omega s) / cos(phi_0)) / (omega s) exactly (the
  integral of tan), evaluated without cancellation as omega s -> 0 (limit v tan(phi_0) s / l);
- the position by m sub-steps: on each, the heading is replaced by the straight line between its
  exact end values, whose arc is integrated exactly (chord = v h sinc(D/2) e^{i (theta_a + theta_b)/2}).

Error bound (rigorous, documented and tested in tests/core/test_chapter5.py): since
|e^{ia} - e^{ib}| <= |a - b| and a C^2 function differs from its chord interpolant by at most
max|theta''| s (h - s) / 2, the position error of one sub-step of length h is at most
|v| max|theta''| h^3 / 12, and of the whole period at most

    |v| * max|theta''| * t_1 * h^2 / 12,     theta'' = (v / l) omega / cos^2 phi,  h = t_1 / m,

t_1 the time the steering moves (after the stop the path is an exact arc). theta and phi carry no
truncation error (rounding only), so in open loop position errors do not feed back and the
bounds of successive periods add. m is chosen per call as the least integer meeting `tol_m`
(default 1e-9 m) for the worst robot (or for each robot: `per_robot`), capped at
`max_substeps`; the bound actually achieved is returned either way.

The steering stop: phi is confined to [-phi_max, phi_max], phi_max < pi/2 (default
pi/2 - 1e-3 rad, i.e. just short of the singularity; a real chassis would set its mechanical
limit, ~0.6 rad). When a held steering rate would drive |phi| past phi_max, phi stops there for
the rest of the period (a rack against its end stop) and the robot drives an exact arc of
radius l / tan(phi_max); the plant counts these events (`stop_hits`). The closed loop of
Theorem 5.2.1 never reaches the stop in continuous time (z_i bounded keeps mu_i = tan phi_i
bounded, and (5.36) has the factor cos^2 phi_i); reaching it means the loop runs outside the
theory (sampling too slow, actuator limits, a reference violating Assumption 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm.core.geometry import FloatArray, cosc, sinc, wrap_angle
from swarm.core.plant import ActuatorLimits, unicycle_step

BoolArray = NDArray[np.bool_]

#: Default steering stop (rad): just short of the model's singularity at pi/2.
DEFAULT_PHI_MAX_RAD = math.pi / 2 - 1e-3

#: Default bound on the position error of one commanded period (m).
DEFAULT_TOL_M = 1e-9

_NO_LIMITS = ActuatorLimits()


def carlike_rate(q: ArrayLike, v: ArrayLike, omega: ArrayLike, wheelbase_m: ArrayLike) -> FloatArray:
    """Right-hand side of (5.1) for q (..., 4) = (x, y, theta, phi): (v cos, v sin, v tan(phi)/l, omega)."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    th, ph = q[..., 2], q[..., 3]
    w = np.asarray(omega, dtype=float) + 0.0 * v
    return np.stack((v * np.cos(th), v * np.sin(th), v * np.tan(ph) / np.asarray(wheelbase_m, dtype=float), w), axis=-1)


def _log1p_ratio(u: FloatArray) -> FloatArray:
    """log(1 + u) / u, stable as u -> 0 (limit 1)."""
    small = np.abs(u) < 1e-8
    safe = np.where(small, 1.0, u)
    return np.where(small, 1.0 - u / 2.0 + u * u / 3.0, np.log1p(safe) / safe)


def heading_change(phi0: ArrayLike, omega: ArrayLike, v: ArrayLike, s: ArrayLike, wheelbase_m: ArrayLike) -> FloatArray:
    """theta(s) - theta(0) under (5.1) with v, omega held and phi(s) = phi0 + omega s, exactly.

    (v / l) int_0^s tan(phi0 + omega r) dr = -(v s / l) log(1 + u) / a, a = omega s,
    u = cos(phi0 + a)/cos(phi0) - 1 = a (cosc(a) - tan(phi0) sinc(a)); needs |phi0 + a| < pi/2.
    """
    phi0, omega, v, s = (np.asarray(x, dtype=float) for x in (phi0, omega, v, s))
    a = omega * s
    mu0 = np.tan(phi0)
    ratio = cosc(a) - mu0 * sinc(a)  # u / a
    return -(v * s / np.asarray(wheelbase_m, dtype=float)) * _log1p_ratio(a * ratio) * ratio


@dataclass(frozen=True)
class CarLikeStep:
    """One held command: the states at t + dt, the position error bound, and what happened."""

    q: FloatArray  # (B, 4), theta wrapped to (-pi, pi]
    error_bound_m: FloatArray  # (B,) bound on |p(t + dt) - p_exact(t + dt)|
    substeps: int
    stop_hit: BoolArray  # (B,) the steering reached +-phi_max within the period


def carlike_step(
    q: ArrayLike,
    v: ArrayLike,
    omega: ArrayLike,
    dt: float,
    wheelbase_m: ArrayLike,
    phi_max_rad: float = DEFAULT_PHI_MAX_RAD,
    tol_m: float = DEFAULT_TOL_M,
    substeps: int | None = None,
    max_substeps: int = 4096,
    per_robot: bool = False,
) -> CarLikeStep:
    """(5.1) over dt with (v, omega) held, q (B, 4); see the module docstring for the method and bound.

    `substeps` fixes m; otherwise m is the least integer with bound <= tol_m for every robot,
    at most `max_substeps`; with `per_robot`, for each robot on its own (so a robot's step does
    not depend on which robots share its batch: an agent's B = 1 and the simulator's B = N agree
    bit for bit; `substeps` of the result is then the largest). |phi| must not exceed phi_max < pi/2
    on entry.
    """
    if not 0 < phi_max_rad < math.pi / 2:
        raise ValueError(f"phi_max_rad must lie in (0, pi/2), got {phi_max_rad}")
    q = np.asarray(q, dtype=float).reshape(-1, 4)
    b = q.shape[0]
    v = np.broadcast_to(np.asarray(v, dtype=float), (b,))
    w = np.broadcast_to(np.asarray(omega, dtype=float), (b,))
    ell = np.broadcast_to(np.asarray(wheelbase_m, dtype=float), (b,))
    x0, y0, th0, ph0 = q.T
    if np.any(np.abs(ph0) > phi_max_rad):
        raise ValueError(f"steering angle {ph0[np.abs(ph0) > phi_max_rad]} beyond the stop +-{phi_max_rad:.6g} rad")
    # Time t1 the steering moves before it meets the stop (dt if it does not).
    target = np.sign(w) * phi_max_rad
    safe_w = np.where(w == 0, 1.0, w)
    t_stop = np.where(w == 0, np.inf, (target - ph0) / safe_w)
    stop_hit = t_stop < dt
    t1 = np.clip(np.minimum(t_stop, dt), 0.0, dt)
    ph1 = np.where(stop_hit, target, ph0 + w * t1)
    # The bound with one sub-step, then the sub-steps it takes to meet tol_m.
    far = np.maximum(np.abs(ph0), np.abs(ph1))
    theta_dd = np.abs(v * w) / (ell * np.cos(far) ** 2)
    bound_one = np.abs(v) * theta_dd * t1**3 / 12.0
    if substeps is None and per_robot and b > 1:
        rows_m = np.array([_least_substeps(float(x), tol_m, max_substeps) for x in bound_one])
        out_q, out_b, hit = np.empty_like(q), np.empty(b), np.empty(b, dtype=bool)
        for m_rows in np.unique(rows_m):
            r = np.flatnonzero(rows_m == m_rows)
            part = carlike_step(q[r], v[r], w[r], dt, ell[r], phi_max_rad, tol_m, int(m_rows), max_substeps)
            out_q[r], out_b[r], hit[r] = part.q, part.error_bound_m, part.stop_hit
        return CarLikeStep(out_q, out_b, int(rows_m.max()), hit)
    if substeps is None:
        m = _least_substeps(float(np.max(bound_one, initial=0.0)), tol_m, max_substeps)
    else:
        m = int(substeps)
    # Phase 1: exact heading at the sub-step nodes, chords of exact arcs between them.
    s = t1[:, None] * (np.arange(m + 1) / m)[None, :]  # (B, m + 1)
    th_nodes = th0[:, None] + heading_change(ph0[:, None], w[:, None], v[:, None], s, ell[:, None])
    d = np.diff(th_nodes, axis=1)
    mid = 0.5 * (th_nodes[:, 1:] + th_nodes[:, :-1])
    length = (v * t1 / m)[:, None] * sinc(0.5 * d)
    x1 = x0 + np.sum(length * np.cos(mid), axis=1)
    y1 = y0 + np.sum(length * np.sin(mid), axis=1)
    # Phase 2 (robots at the stop): steering fixed at +-phi_max, an exact arc for the rest of dt.
    pose = np.stack((x1, y1, th_nodes[:, -1]), axis=-1)
    if np.any(stop_hit):
        rest = dt - t1
        arc = unicycle_step(pose, v * rest, v * rest * np.tan(ph1) / ell, 1.0)
        pose = np.where(stop_hit[:, None], arc, pose)
    out = np.column_stack((pose[:, 0], pose[:, 1], wrap_angle(pose[:, 2]), ph1))
    return CarLikeStep(out, bound_one / m**2, m, stop_hit)


def _least_substeps(bound_one: float, tol_m: float, max_substeps: int) -> int:
    """The least m with bound_one / m^2 <= tol_m, within [1, max_substeps]."""
    need = math.sqrt(bound_one / tol_m) if tol_m > 0 else float(max_substeps)
    return int(min(max(math.ceil(need), 1), max_substeps))


class SimulatedCarLikes:
    """B car-like robots (5.1) behind the Plant protocol: pose (B, 3), command(v, omega, dt), displace.

    omega is the steering rate (rad/s). `limits` clip v and the steering rate before each period;
    `phi_max_rad` is the steering stop. `error_bound_m` accumulates each robot's position error
    bound over the commands so far (valid in open loop: theta and phi are exact); `stop_hits`
    counts the periods in which a robot's steering met the stop.
    """

    def __init__(
        self,
        states: ArrayLike,
        wheelbase_m: float | ArrayLike,
        limits: ActuatorLimits = _NO_LIMITS,
        phi_max_rad: float = DEFAULT_PHI_MAX_RAD,
        tol_m: float = DEFAULT_TOL_M,
    ) -> None:
        """`states` (B, 4) = (x, y, theta, phi), or poses (B, 3) with the steering straight (phi = 0)."""
        q = np.asarray(states, dtype=float)
        q = q.reshape(-1, q.shape[-1]) if q.ndim else q
        if q.shape[-1] == 3:
            q = np.column_stack((q, np.zeros(q.shape[0])))
        if q.shape[-1] != 4:
            raise ValueError(f"states must be (B, 4) or (B, 3), got shape {np.shape(states)}")
        if np.any(np.abs(q[:, 3]) > phi_max_rad):
            raise ValueError(
                f"initial steering {q[:, 3]} beyond the stop +-{phi_max_rad:.6g} rad (model singular at pi/2)"
            )
        self._q = q.copy()
        self.wheelbase_m = np.broadcast_to(np.asarray(wheelbase_m, dtype=float), (q.shape[0],)).copy()
        if np.any(self.wheelbase_m <= 0):
            raise ValueError(f"wheelbase_m must be > 0, got {self.wheelbase_m}")
        self.limits = limits
        self.phi_max_rad = phi_max_rad
        self.tol_m = tol_m
        self.error_bound_m = np.zeros(q.shape[0])
        self.stop_hits = np.zeros(q.shape[0], dtype=np.int64)

    @property
    def pose(self) -> FloatArray:
        """(B, 3): (x, y, theta) of each robot (rear-axle mid-point), as for the unicycle plant."""
        return self._q[:, :3].copy()

    @property
    def phi(self) -> FloatArray:
        """(B,): steering angles in [-phi_max, phi_max]."""
        return self._q[:, 3].copy()

    @property
    def state(self) -> FloatArray:
        """(B, 4): (x, y, theta, phi)."""
        return self._q.copy()

    def command(self, v: ArrayLike, omega: ArrayLike, dt: float) -> None:
        """Hold (v, steering rate omega), each (B,), for dt seconds (after the actuator limits)."""
        v_lim, w_lim = self.limits.apply(v, omega)
        step = carlike_step(self._q, v_lim, w_lim, dt, self.wheelbase_m, self.phi_max_rad, self.tol_m, per_robot=True)
        self._q = step.q
        self.error_bound_m += step.error_bound_m
        self.stop_hits += step.stop_hit

    def displace(self, b: int, dx: float, dy: float) -> None:
        self._q[b, 0] += dx
        self._q[b, 1] += dy


__all__ = [
    "DEFAULT_PHI_MAX_RAD",
    "DEFAULT_TOL_M",
    "CarLikeStep",
    "SimulatedCarLikes",
    "carlike_rate",
    "carlike_step",
    "heading_change",
]
