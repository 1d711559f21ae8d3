"""A small pure simulation harness for the Chapter 5 law: a formation of N car-like robots.

Centralised (B = N, every robot a slot, non-neighbours at zero gain), in two modes:

- `simulate_continuous`: the closed loop (5.1) + (5.19), (5.36) with the law evaluated
  continuously, integrated by DOP853 at tight tolerances: the theorem's setting, the reference
  for everything else;
- `simulate_sampled`: the law sampled every dt and held (zero-order hold) on a
  `SimulatedCarLikes` plant: what a runtime does.

Each evaluation runs the law in the order a distributed runtime would: every robot's speed v_j
(5.19) from the errors e_j, then the error rates e_j' (which need v_j), then the steering
rates (5.36) from the neighbours' e_j'. Not wired into swarm.sim; see the package docstring.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from swarm.core.carlike import SimulatedCarLikes, carlike_rate
from swarm.core.errors import heading_error
from swarm.core.geometry import FloatArray
from swarm.core.laws.chapter5.backstepping import (
    CarLikeCommand,
    CarLikeGains,
    CarLikeInputs,
    error_rate,
    lyapunov,
    lyapunov_rate,
    speed_law,
    steering_law,
)
from swarm.core.laws.chapter5.desired import CarLikeDesiredStates, carlike_desired_states
from swarm.core.laws.formation import FormationReference
from swarm.core.laws.saturation import Saturation


@dataclass(frozen=True)
class CarLikeFormation(FormationReference):
    """Reference, wheelbase and gains of N car-like robots: c_e, c_theta, c_z (N,), c_pair (N, N)."""

    wheelbase_m: float
    c_e: FloatArray
    c_theta: FloatArray
    c_z: FloatArray
    c_pair: FloatArray
    chi: Saturation

    @property
    def size(self) -> int:
        return int(np.asarray(self.c_theta).size)

    @property
    def gains(self) -> CarLikeGains:
        n = self.size
        return CarLikeGains(
            c_e=np.broadcast_to(np.asarray(self.c_e, dtype=float), (n,)),
            c_theta=np.broadcast_to(np.asarray(self.c_theta, dtype=float), (n,)),
            c_z=np.broadcast_to(np.asarray(self.c_z, dtype=float), (n,)),
            c_pair=np.asarray(self.c_pair, dtype=float),
            wheelbase_m=np.full(n, float(self.wheelbase_m)),
            chi=self.chi,
        )

    def desired(self, t: ArrayLike) -> CarLikeDesiredStates:
        """(5.3)-(5.4) at times t (T,)."""
        return carlike_desired_states(self.trajectory, self.shape, t, self.wheelbase_m)

    def on_desired(self, t: float = 0.0) -> FloatArray:
        """(N, 4): every robot exactly on its desired state at t (p^d, theta^d, phi^d)."""
        d = self.desired(np.array([t]))
        return np.column_stack((d.p[0], d.theta[0], d.phi[0]))

    def inputs(self, t: float, x: ArrayLike) -> CarLikeInputs:
        """Every robot's inputs at t for states x (N, 4), all N robots as slots (e_rate_nbr not yet)."""
        q = np.asarray(x, dtype=float).reshape(-1, 4)
        d = self.desired(np.array([t]))
        e = d.p[0] - q[:, :2]
        n = self.size
        return CarLikeInputs(
            theta=q[:, 2],
            phi=q[:, 3],
            e=e,
            theta_e=heading_error(d.theta[0], q[:, 2]),
            v_d=d.v[0],
            v_d_rate=d.v_rate[0],
            heading_rate_d=d.heading_rate[0],
            heading_accel_d=d.heading_accel[0],
            e_nbr=np.broadcast_to(e, (n, n, 2)),
        )

    def command(self, t: float, x: ArrayLike) -> tuple[CarLikeInputs, CarLikeCommand]:
        """Speeds (5.19), then the error rates they imply, then steering rates (5.36)."""
        inp = self.inputs(t, x)
        g = self.gains
        v = speed_law(inp, g)
        e_rate = error_rate(inp, v)
        full = CarLikeInputs(**{**inp.__dict__, "e_rate_nbr": np.broadcast_to(e_rate, (self.size, self.size, 2))})
        return full, steering_law(full, g, v)

    def rate(self, t: float, x: ArrayLike) -> FloatArray:
        """The closed loop's x' (N, 4)."""
        q = np.asarray(x, dtype=float).reshape(-1, 4)
        _, cmd = self.command(t, q)
        return carlike_rate(q, cmd.v, cmd.omega, self.wheelbase_m)

    def lyapunov(self, t: float, x: ArrayLike) -> float:
        """V = (5.17) + sum_i z_i^2 at (t, x)."""
        inp, cmd = self.command(t, x)
        return lyapunov(inp.e, inp.theta_e, cmd.z, self.gains.c_e, self.gains.c_pair)

    def lyapunov_rate(self, t: float, x: ArrayLike) -> float:
        """V' = -2 sum_i (c^theta theta_e^2 + c^z z^2 + eta chi(eta)) at (t, x)."""
        inp, cmd = self.command(t, x)
        return lyapunov_rate(cmd, inp.theta_e, self.gains)


def simulate_continuous(
    formation: CarLikeFormation, x0: ArrayLike, t_eval: ArrayLike, rtol: float = 1e-11, atol: float = 1e-12
) -> FloatArray:
    """States (T, N, 4) at times t_eval (from t_eval[0]) of the continuous closed loop (DOP853)."""
    t_eval = np.asarray(t_eval, dtype=float)
    x0 = np.asarray(x0, dtype=float)
    shape = x0.shape

    def rhs(t: float, y: FloatArray) -> FloatArray:
        return formation.rate(t, y.reshape(shape)).ravel()

    sol = solve_ivp(rhs, (t_eval[0], t_eval[-1]), x0.ravel(), method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"car-like closed loop: integration failed at t = {sol.t[-1]:.6g}: {sol.message}")
    return np.asarray(sol.y.T.reshape(len(t_eval), *shape))


def simulate_sampled(formation: CarLikeFormation, plant: SimulatedCarLikes, dt: float, steps: int) -> FloatArray:
    """States (steps + 1, N, 4) of the law sampled at t_k = k dt and held on `plant` (moved in place)."""
    out = np.empty((steps + 1, formation.size, 4))
    out[0] = plant.state
    for k in range(steps):
        _, cmd = formation.command(k * dt, plant.state)
        plant.command(cmd.v, cmd.omega, dt)
        out[k + 1] = plant.state
    return out


__all__ = ["CarLikeFormation", "simulate_continuous", "simulate_sampled"]
