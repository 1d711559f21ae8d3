"""A small continuous-time oracle: a Chapter 3 law and its plant on a fixed graph, integrated by RK4.

The law is evaluated inside every Runge-Kutta stage (no zero-order hold), with every robot's
slots holding all N robots and zero pair gains off the graph, so the result is the thesis's
closed loop (3.6, 3.7), (3.21, 3.28) or (3.6, 3.38) up to RK4's O(step^4) error. It serves
tests and comparisons; it is not the runtime (swarm.core.step) and does not touch it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from swarm.core.dynamic_plant import RigidBodies, dynamic_unicycle_rate
from swarm.core.geometry import FloatArray
from swarm.core.laws.chapter3.dynamic import DynamicGains, DynamicInputs, dynamic_cascade
from swarm.core.laws.chapter3.inputs import CascadeGains, CascadeInputs, error_rates, robot_frame_errors
from swarm.core.laws.chapter3.kinematic import kinematic_cascade
from swarm.core.laws.chapter3.reference_rates import desired_accelerations
from swarm.core.laws.chapter3.saturated import saturated_cascade
from swarm.core.laws.formation import FormationReference
from swarm.core.laws.saturation import Saturation
from swarm.core.plant import unicycle_rate
from swarm.core.reference import HeadingMode, desired_states

Chapter3Law = Literal["kinematic", "dynamic", "saturated"]


@dataclass(frozen=True)
class FixedFormation(FormationReference):
    """A reference, formation-wide gains c (N, 3), c_pair (N, N, 3), and what the chosen law adds."""

    c: FloatArray
    c_pair: FloatArray
    heading: HeadingMode = "forward"
    c_vx: FloatArray | None = None  # dynamic law (3.28)
    c_vv: FloatArray | None = None
    c_omega: FloatArray | None = None
    bodies: RigidBodies | None = None
    alpha: Saturation | None = None  # saturated law (3.38)
    gamma: Saturation | None = None


@dataclass(frozen=True)
class ClosedLoopRun:
    """Samples at t (T,): state (T, N, 3 or 5), errors (3.5) (T, N, 3), nominal (v, omega) (3.7)/(3.22) (T, N)."""

    t: FloatArray
    state: FloatArray
    error: FloatArray
    v_bar: FloatArray
    omega_bar: FloatArray


def desired_start(f: FixedFormation, t0: float = 0.0) -> FloatArray:
    """Every robot exactly on its desired state at t0: (N, 5) = pose and (v^d, omega^d) (take [:, :3] for poses)."""
    d = desired_states(f.trajectory, f.shape, np.array([t0]), f.heading)
    return np.concatenate((d.p[0], d.theta[0][:, None], d.v[0][:, None], d.omega[0][:, None]), axis=-1)


def simulate_closed_loop(
    law: Chapter3Law, f: FixedFormation, state0: ArrayLike, duration_s: float, step_s: float
) -> ClosedLoopRun:
    """RK4 of the closed loop from state0 ((N, 3) poses; (N, 5) with (v, omega) for "dynamic"), sampled every step."""
    steps = int(round(duration_s / step_s))
    half: FloatArray = np.arange(2 * steps + 1, dtype=float) * (0.5 * step_s)
    d = desired_states(f.trajectory, f.shape, half, f.heading)
    gains = CascadeGains(np.asarray(f.c, dtype=float), np.asarray(f.c_pair, dtype=float))
    n = gains.c.shape[0]
    rhs: Callable[[int, FloatArray], FloatArray]

    def errors(k: int, s: FloatArray) -> tuple[FloatArray, CascadeInputs]:
        err = robot_frame_errors(s[:, :3], d.p[k], d.theta[k])
        return err, CascadeInputs(err, d.v[k], d.omega[k], np.broadcast_to(err, (n, n, 3)))

    if law == "dynamic":
        assert f.bodies is not None and f.c_vx is not None and f.c_vv is not None and f.c_omega is not None
        bodies = f.bodies
        dgains = DynamicGains(gains, np.asarray(f.c_vx), np.asarray(f.c_vv), np.asarray(f.c_omega))
        dv_d, dw_d = desired_accelerations(f.trajectory, f.shape, half, f.heading)

        def rhs(k: int, s: FloatArray) -> FloatArray:
            err, kin = errors(k, s)
            rates = error_rates(err, s[:, 3], s[:, 4], d.v[k], d.omega[k])
            x = DynamicInputs(kin, s[:, 3], s[:, 4], dv_d[k], dw_d[k], np.broadcast_to(rates, (n, n, 3)))
            return dynamic_unicycle_rate(s, *dynamic_cascade(x, dgains, bodies), bodies)

    elif law == "saturated":
        assert f.alpha is not None and f.gamma is not None
        alpha, gamma = f.alpha, f.gamma

        def rhs(k: int, s: FloatArray) -> FloatArray:
            return unicycle_rate(s, *saturated_cascade(errors(k, s)[1], gains, alpha, gamma))

    else:

        def rhs(k: int, s: FloatArray) -> FloatArray:
            return unicycle_rate(s, *kinematic_cascade(errors(k, s)[1], gains))

    s = np.asarray(state0, dtype=float).copy()
    states = np.empty((steps + 1, *s.shape))
    states[0] = s
    h = step_s
    for i in range(steps):
        k1 = rhs(2 * i, s)
        k2 = rhs(2 * i + 1, s + 0.5 * h * k1)
        k3 = rhs(2 * i + 1, s + 0.5 * h * k2)
        k4 = rhs(2 * i + 2, s + h * k3)
        s = s + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        states[i + 1] = s
    idx = 2 * np.arange(steps + 1)
    err = robot_frame_errors(states[..., :3], d.p[idx], d.theta[idx])
    nbr = np.broadcast_to(err[:, None, :, :], (steps + 1, n, n, 3))
    v_bar, w_bar = kinematic_cascade(
        CascadeInputs(err.reshape(-1, 3), d.v[idx].ravel(), d.omega[idx].ravel(), nbr.reshape(-1, n, 3)),
        CascadeGains(np.tile(gains.c, (steps + 1, 1)), np.tile(gains.c_pair, (steps + 1, 1, 1))),
    )
    return ClosedLoopRun(half[idx], states, err, v_bar.reshape(-1, n), w_bar.reshape(-1, n))
