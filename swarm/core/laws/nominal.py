"""The nominal (unsaturated) Chapter 4 laws: (4.13, 4.14), (4.27), (4.33, 4.34), Thm 4.2.7."""

from __future__ import annotations

import numpy as np

from swarm.core.geometry import FloatArray, rotate_inverse, sinc_cosc
from swarm.core.laws.inputs import LocalGains, LocalInputs


def coupling_sum(x: LocalInputs, g: LocalGains) -> FloatArray:
    """sum_j C_ij^sigma sigma_ij, world frame, (B, 2)."""
    sigma = x.e[:, None, :] - x.e_nbr
    return np.sum(g.c_sigma * sigma, axis=1)


def _feedback_law(x: LocalInputs, u_world: FloatArray, theta_term: FloatArray) -> tuple[FloatArray, FloatArray]:
    """v = v^d + (1 0) R^T u, omega = omega^d + theta_term + v^d u^T R (cosc, sinc)."""
    u_body = rotate_inverse(x.theta, u_world)
    v = x.v_d + u_body[:, 0]
    sinc_e, cosc_e = sinc_cosc(x.theta_e)
    omega = x.omega_d + theta_term + x.v_d * (u_body[:, 0] * cosc_e + u_body[:, 1] * sinc_e)
    return v, omega


def tracking_coordination(x: LocalInputs, g: LocalGains) -> tuple[FloatArray, FloatArray]:
    """Tracking and coordination, (4.13) and (4.14) (Theorem 4.2.1).

    v_i = v_i^d + (1 0) R^T(theta_i) (C_i^e e_i + sum_j C_ij^sigma sigma_ij)
    omega_i = omega_i^d + c_i^theta theta_i^e
              + v_i^d (e_i^T C_i^e + sum_j sigma_ij^T C_ij^sigma) R(theta_i) ((cos th^e - 1)/th^e, sin th^e/th^e)

    With tracking gains on one robot only this is the leader-follower law of Theorem 4.2.7.
    """
    u = g.c_e * x.e + coupling_sum(x, g)
    return _feedback_law(x, u, g.c_theta * x.theta_e)


def angular_synchronisation(x: LocalInputs, g: LocalGains) -> tuple[FloatArray, FloatArray]:
    """(4.13) with (4.27) (Corollary 4.2.3): adds sum_j c_ij^theta (theta_i^e - theta_j^e) to omega."""
    u = g.c_e * x.e + coupling_sum(x, g)
    sync = np.sum(g.c_theta_pair * (x.theta_e[:, None] - x.theta_e_nbr), axis=1)
    return _feedback_law(x, u, g.c_theta * x.theta_e + sync)


def pure_coordination(x: LocalInputs, g: LocalGains) -> tuple[FloatArray, FloatArray]:
    """Pure coordination, (4.33) and (4.34) (Theorem 4.2.4): (4.13, 4.14) without C_i^e e_i."""
    return _feedback_law(x, coupling_sum(x, g), g.c_theta * x.theta_e)
