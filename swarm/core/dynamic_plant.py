"""The dynamic unicycle (3.21): forces and torques in, mass and inertia as parameters.

    x' = v cos theta,  y' = v sin theta,  theta' = omega,  v' = F / m,  omega' = tau / J     (3.21)

State per robot: (x, y, theta, v, omega). With (F, tau) held over a period (zero-order hold)
v, omega and theta are polynomials in time and are stepped exactly. The position is the
integral of (v cos theta, v sin theta). It has a closed form in Fresnel integrals when tau != 0,
but that cancels catastrophically as tau -> 0 (the arguments grow like omega J / tau), so it is
only the tests' oracle; the plant uses composite n-point Gauss-Legendre quadrature over S equal
substeps, S doubled until a rigorous bound on the error is below a tolerance (1e-12 m by
default; S = 1 for ordinary periods).

Error bound. Over a substep of length h, the Gauss-Legendre error of a real analytic f is
h^(2n+1) (n!)^4 / ((2n+1) ((2n)!)^3) |f^(2n)(xi)|, and Cauchy's estimate on discs of radius r
about the substep gives |f^(2n)| <= (2n)! M / r^(2n). For z in those discs (|z| <= h + r,
|Im z| <= r, local time z), |v + a z| <= V + |a| (h + r) and |exp(i theta(z))| <= exp(r (W + |alpha| (h + r))),
V, W bounds of |v|, |omega| over the period, a = F/m, alpha = tau/J. So each coordinate errs by at most

    h (h/r)^(2n) (n!)^4 / ((2n+1) ((2n)!)^2) (V + |a| (h + r)) exp(r (W + |alpha| (h + r)))

per substep (the real and imaginary parts continue analytically with the same bound); the
position error over the period is at most sqrt(2) S times that, minimised over r. Rounding adds
~1e-16 of |p| per step on top. With n = 4, v ~ 1 m/s, omega ~ 5 rad/s and dt = 0.01 s the bound
is ~3e-21 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from swarm.core.geometry import FloatArray, wrap_angle

#: Gauss-Legendre points per substep.
QUADRATURE_NODES = 4
_XI, _WEIGHTS = np.polynomial.legendre.leggauss(QUADRATURE_NODES)
_K = math.factorial(QUADRATURE_NODES) ** 4 / ((2 * QUADRATURE_NODES + 1) * math.factorial(2 * QUADRATURE_NODES) ** 2)
#: Disc radii tried for the Cauchy estimate, as multiples of the substep.
_RADII = 2.0 ** np.arange(1, 48)


@dataclass(frozen=True)
class RigidBodies:
    """m_i (kg) and J_i (kg m^2, about the vertical axis through the barycentre) of B robots, (3.21)."""

    mass_kg: FloatArray
    inertia_kg_m2: FloatArray

    def __post_init__(self) -> None:
        m, j = np.asarray(self.mass_kg, dtype=float), np.asarray(self.inertia_kg_m2, dtype=float)
        if np.any(~(m > 0)) or np.any(~(j > 0)):
            raise ValueError(f"mass and inertia must be > 0 (3.21): got m = {m.tolist()}, J = {j.tolist()}")
        object.__setattr__(self, "mass_kg", m)
        object.__setattr__(self, "inertia_kg_m2", j)


def dynamic_unicycle_rate(state: ArrayLike, force: ArrayLike, torque: ArrayLike, bodies: RigidBodies) -> FloatArray:
    """Right-hand side of (3.21) for state (B, 5) = (x, y, theta, v, omega)."""
    s = np.asarray(state, dtype=float)
    th, v, w = s[..., 2], s[..., 3], s[..., 4]
    a = np.asarray(force, dtype=float) / bodies.mass_kg
    alpha = np.asarray(torque, dtype=float) / bodies.inertia_kg_m2
    return np.stack((v * np.cos(th), v * np.sin(th), w, a, alpha), axis=-1)


def quadrature_error_bound(
    speed_max: FloatArray, accel: FloatArray, rate_max: FloatArray, ang_accel: FloatArray, dt: float, substeps: int
) -> FloatArray:
    """The module docstring's bound on the position error (m) of one period, per robot (B,)."""
    h = dt / substeps
    r = h * _RADII[None, :]
    n2 = 2 * QUADRATURE_NODES
    mag = speed_max[:, None] + np.abs(accel)[:, None] * (h + r)
    growth = r * (rate_max[:, None] + np.abs(ang_accel)[:, None] * (h + r))
    with np.errstate(over="ignore", invalid="ignore"):
        size = np.where(mag > 0, mag * np.exp(growth), 0.0)  # a robot at rest errs by nothing
    per_substep = h * (1.0 / _RADII[None, :]) ** n2 * _K * size
    return np.min(math.sqrt(2.0) * substeps * per_substep, axis=1)


def dynamic_unicycle_step(
    state: ArrayLike,
    force: ArrayLike,
    torque: ArrayLike,
    bodies: RigidBodies,
    dt: float,
    tolerance_m: float = 1e-12,
    max_substeps: int = 1 << 16,
    per_robot: bool = False,
    substeps: int | None = None,
) -> tuple[FloatArray, FloatArray]:
    """(3.21) over dt with (F, tau) held: (next state (B, 5), bound on each robot's position error (B,) m).

    S is doubled until every robot's bound is met; with `per_robot`, for each robot on its own (a
    robot's step then does not depend on its batch: B = 1 and B = N agree bit for bit); `substeps`
    fixes S.
    """
    s = np.asarray(state, dtype=float).reshape(-1, 5)
    a = np.broadcast_to(np.asarray(force, dtype=float) / bodies.mass_kg, s.shape[:1])
    alpha = np.broadcast_to(np.asarray(torque, dtype=float) / bodies.inertia_kg_m2, s.shape[:1])
    th0, v0, w0 = s[:, 2], s[:, 3], s[:, 4]
    speed_max = np.abs(v0) + np.abs(a) * dt
    rate_max = np.abs(w0) + np.abs(alpha) * dt
    if substeps is None and per_robot and s.shape[0] > 1:
        rows_s = np.ones(s.shape[0], dtype=np.int64)
        bound = quadrature_error_bound(speed_max, a, rate_max, alpha, dt, 1)
        todo = (bound > tolerance_m) & (rows_s < max_substeps)
        while todo.any():
            rows_s[todo] *= 2
            for sub in np.unique(rows_s[todo]):
                r = todo & (rows_s == sub)
                bound[r] = quadrature_error_bound(speed_max[r], a[r], rate_max[r], alpha[r], dt, int(sub))
            todo = (bound > tolerance_m) & (rows_s < max_substeps)
        nxt, out_b = np.empty_like(s), np.empty(s.shape[0])
        f = np.broadcast_to(np.asarray(force, dtype=float), s.shape[:1])
        tq = np.broadcast_to(np.asarray(torque, dtype=float), s.shape[:1])
        for sub in np.unique(rows_s):
            r = np.flatnonzero(rows_s == sub)
            part = RigidBodies(_rows(bodies.mass_kg, r), _rows(bodies.inertia_kg_m2, r))
            nxt[r], out_b[r] = dynamic_unicycle_step(
                s[r], f[r], tq[r], part, dt, tolerance_m, max_substeps, substeps=int(sub)
            )
        return nxt, out_b
    if substeps is None:
        substeps = 1
        bound = quadrature_error_bound(speed_max, a, rate_max, alpha, dt, substeps)
        while np.any(bound > tolerance_m) and substeps < max_substeps:
            substeps *= 2
            bound = quadrature_error_bound(speed_max, a, rate_max, alpha, dt, substeps)
    else:
        bound = quadrature_error_bound(speed_max, a, rate_max, alpha, dt, substeps)
    h = dt / substeps
    t = ((np.arange(substeps)[:, None] + 0.5 * (_XI[None, :] + 1.0)) * h).ravel()  # nodes in [0, dt]
    wts = np.tile(0.5 * h * _WEIGHTS, substeps)
    v = v0[:, None] + a[:, None] * t
    th = th0[:, None] + w0[:, None] * t + 0.5 * alpha[:, None] * t * t
    dx = np.sum(wts * v * np.cos(th), axis=1)
    dy = np.sum(wts * v * np.sin(th), axis=1)
    nxt = np.stack(
        (
            s[:, 0] + dx,
            s[:, 1] + dy,
            wrap_angle(th0 + w0 * dt + 0.5 * alpha * dt * dt),
            v0 + a * dt,
            w0 + alpha * dt,
        ),
        axis=-1,
    )
    return nxt, bound


def _rows(a: FloatArray, r: np.ndarray) -> FloatArray:
    return a[r] if a.ndim else a


class DynamicUnicycles:
    """B dynamic unicycles (3.21): the Plant interface with (F, tau) in place of (v, omega).

    `command(force_n, torque_n_m, dt)` holds the inputs for dt; `pose` and `displace` are as for
    swarm.core.plant.SimulatedUnicycles, and `velocity` gives the measured (v, omega) the dynamic
    law (3.28) needs. `last_error_bound_m` is the quadrature bound of the last command, per robot.
    """

    def __init__(self, states: ArrayLike, bodies: RigidBodies, tolerance_m: float = 1e-12) -> None:
        self._s = np.asarray(states, dtype=float).reshape(-1, 5).copy()
        self.bodies = bodies
        self.tolerance_m = tolerance_m
        self.last_error_bound_m = np.zeros(self._s.shape[0])

    @property
    def pose(self) -> FloatArray:
        return self._s[:, :3].copy()

    @property
    def velocity(self) -> FloatArray:
        """(B, 2): (v, omega) of each robot."""
        return self._s[:, 3:].copy()

    @property
    def state(self) -> FloatArray:
        return self._s.copy()

    def command(self, force: ArrayLike, torque: ArrayLike, dt: float) -> None:
        self._s, self.last_error_bound_m = dynamic_unicycle_step(
            self._s, force, torque, self.bodies, dt, self.tolerance_m, per_robot=True
        )

    def displace(self, b: int, dx: float, dy: float) -> None:
        self._s[b, 0] += dx
        self._s[b, 1] += dy
