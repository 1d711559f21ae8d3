"""The dynamic cascaded law (3.27)/(3.28) of Theorem 3.2.7, for the dynamic unicycle (3.21)."""

from __future__ import annotations

from dataclasses import dataclass

from swarm.core.dynamic_plant import RigidBodies
from swarm.core.geometry import FloatArray
from swarm.core.laws.chapter3.inputs import CascadeGains, CascadeInputs, coupled_feedback, error_rates
from swarm.core.laws.chapter3.kinematic import kinematic_cascade


@dataclass(frozen=True)
class DynamicInputs:
    """What (3.28) needs beyond (3.7): robot i's measured velocities (the plant's state), its
    reference accelerations d/dt v_i^d, d/dt omega_i^d, and its neighbours' error rates (3.6).

    kinematic: CascadeInputs; v, omega, dv_d, domega_d: (B,); error_rate_nbr: (B, K, 3).
    """

    kinematic: CascadeInputs
    v: FloatArray
    omega: FloatArray
    dv_d: FloatArray
    domega_d: FloatArray
    error_rate_nbr: FloatArray


@dataclass(frozen=True)
class DynamicGains:
    """The kinematic gains of (3.22) and c_i^vx, c_i^vv, c_i^omega of (3.28), each (B,)."""

    kinematic: CascadeGains
    c_vx: FloatArray
    c_vv: FloatArray
    c_omega: FloatArray


def nominal_velocity_rates(x: DynamicInputs, g: CascadeGains) -> tuple[FloatArray, FloatArray]:
    """d/dt of (3.22) along (3.21), exactly (no differencing):

    v_bar' = v^d' + u_x' - omega^d' u_y - omega^d u_y',  omega_bar' = omega^d' + u_theta',
    u = c e_i + sum_j c~_ij (e_i - e_j) and u' the same with the error rates (3.6) of i and j.
    """
    k = x.kinematic
    u = coupled_feedback(k.error, k.error_nbr, g)
    own_rate = error_rates(k.error, x.v, x.omega, k.v_d, k.omega_d)
    du = coupled_feedback(own_rate, x.error_rate_nbr, g)
    dv_bar = x.dv_d + du[:, 0] - x.domega_d * u[:, 1] - k.omega_d * du[:, 1]
    return dv_bar, x.domega_d + du[:, 2]


def dynamic_cascade(x: DynamicInputs, g: DynamicGains, bodies: RigidBodies) -> tuple[FloatArray, FloatArray]:
    """(3.28): F_i = m_i (v_bar_i' + c_i^vx x_i^e - c_i^vv v_i^e),  tau_i = J_i (omega_bar_i' - c_i^omega omega_i^e),

    with v_bar_i, omega_bar_i the kinematic law (3.22) = (3.7) and v_i^e = v_i - v_bar_i,
    omega_i^e = omega_i - omega_bar_i (3.23). Returns (F (N), tau (N m)), each (B,).
    """
    v_bar, w_bar = kinematic_cascade(x.kinematic, g.kinematic)
    dv_bar, dw_bar = nominal_velocity_rates(x, g.kinematic)
    x_e = x.kinematic.error[:, 0]
    force = bodies.mass_kg * (dv_bar + g.c_vx * x_e - g.c_vv * (x.v - v_bar))
    torque = bodies.inertia_kg_m2 * (dw_bar - g.c_omega * (x.omega - w_bar))
    return force, torque
