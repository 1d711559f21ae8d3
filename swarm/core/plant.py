"""Robot plants behind one small protocol; the unicycle (4.1) integrated exactly."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from swarm.core.geometry import FloatArray, sinc_cosc, wrap_angle


@dataclass(frozen=True)
class ActuatorLimits:
    """|v| <= v_max_m_s and |omega| <= omega_max_rad_s, (3.35); infinite means unlimited."""

    v_max_m_s: float = float("inf")
    omega_max_rad_s: float = float("inf")

    def apply(self, v: ArrayLike, omega: ArrayLike) -> tuple[FloatArray, FloatArray]:
        # Copies either way; an unlimited input skips np.clip, which costs µs on every tick.
        v_out: FloatArray = np.array(v, dtype=float)
        w_out: FloatArray = np.array(omega, dtype=float)
        if self.v_max_m_s != float("inf"):
            v_out = np.clip(v_out, -self.v_max_m_s, self.v_max_m_s)
        if self.omega_max_rad_s != float("inf"):
            w_out = np.clip(w_out, -self.omega_max_rad_s, self.omega_max_rad_s)
        return v_out, w_out


#: The E-Puck's limits used in the thesis's experiments (Section 4.4, Appendix D).
EPUCK = ActuatorLimits(v_max_m_s=0.13, omega_max_rad_s=1.7)


def unicycle_step(q: ArrayLike, v: ArrayLike, omega: ArrayLike, dt: float) -> FloatArray:
    """Exact solution of (4.1) over dt with (v, omega) held; q is (..., 3) = (x, y, theta).

    The arc formula is written with sin(a)/a and (cos(a) - 1)/a, a = omega dt, so it stays
    exact and stable as omega -> 0 (a straight segment).
    """
    q = np.asarray(q, dtype=float)
    vdt = np.asarray(v, dtype=float) * dt
    a = np.asarray(omega, dtype=float) * dt
    th = q[..., 2]
    s, c1 = sinc_cosc(a)
    c1 = -c1  # (1 - cos a)/a
    cos_th, sin_th = np.cos(th), np.sin(th)
    x = q[..., 0] + vdt * (cos_th * s - sin_th * c1)
    y = q[..., 1] + vdt * (sin_th * s + cos_th * c1)
    out = np.empty((*x.shape, 3))
    out[..., 0], out[..., 1], out[..., 2] = x, y, wrap_angle(th + a)
    return out


def unicycle_rate(q: ArrayLike, v: ArrayLike, omega: ArrayLike) -> FloatArray:
    """Right-hand side of (4.1): (v cos theta, v sin theta, omega)."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    return np.stack((v * np.cos(q[..., 2]), v * np.sin(q[..., 2]), np.asarray(omega) + 0.0 * v), axis=-1)


class Plant(Protocol):
    """What an agent needs of its B robots: read their poses, command them for one period, displace one.

    Simulated unicycles implement it here, any mix of plants in swarm.core.plants (SimulatedPlants,
    whose `state` adds the car-likes' steering angles or the dynamic unicycles' velocities, and
    whose command takes each robot's own inputs), a plug-in plant model's robots too
    (swarm.core.plant_models, docs/api.md, Plug-ins); a real robot's driver can stand behind it later.
    """

    @property
    def pose(self) -> FloatArray:
        """(B, 3): (x, y, theta) of each robot in the world frame."""
        ...

    def command(self, v: FloatArray, omega: FloatArray, dt: float) -> None:
        """Apply (v, omega) (each (B,)) for dt seconds (limits are the plant's own)."""
        ...

    def displace(self, b: int, dx: float, dy: float) -> None:
        """Move robot b (0-based within this plant) by (dx, dy) m: how perturbations reach a simulated robot."""
        ...


class SimulatedUnicycles:
    """B unicycles (4.1) stepped exactly, with actuator limits applied to every command."""

    def __init__(self, poses: ArrayLike, limits: ActuatorLimits = ActuatorLimits()) -> None:
        self._q = np.asarray(poses, dtype=float).reshape(-1, 3).copy()
        self.limits = limits

    @property
    def pose(self) -> FloatArray:
        return self._q.copy()

    @property
    def state(self) -> FloatArray:
        """(B, 3): the full state, which for the kinematic unicycle is its pose (swarm.core.plants)."""
        return self._q.copy()

    def command(self, v: ArrayLike, omega: ArrayLike, dt: float) -> None:
        v_lim, w_lim = self.limits.apply(v, omega)
        self._q = unicycle_step(self._q, v_lim, w_lim, dt)

    def displace(self, b: int, dx: float, dy: float) -> None:
        self._q[b, 0] += dx
        self._q[b, 1] += dy
