"""The saturated Chapter 4 laws: (4.41)-(4.43) (Theorem 4.2.8) and (4.62) (Corollary 4.2.9)."""

from __future__ import annotations

from typing import Literal

import numpy as np

from swarm.core.geometry import FloatArray, rotate_inverse, sinc_cosc
from swarm.core.laws.inputs import LocalGains, LocalInputs
from swarm.core.laws.saturation import Saturation

#: "thesis": one normaliser 1 + sum_j sigma^T C sigma per robot, as printed in (4.41).
#: "per-edge": sum_j C sigma_ij / (1 + sigma_ij^T C sigma_ij), which makes (4.51) -> (4.52) exact.
Normaliser = Literal["thesis", "per-edge"]


def normalised_coupling(x: LocalInputs, g: LocalGains, normaliser: Normaliser) -> FloatArray:
    """The coupling term of (4.41)/(4.62), world frame, (B, 2)."""
    sigma = x.e[:, None, :] - x.e_nbr
    c_sigma = g.c_sigma * sigma
    quad = np.sum(sigma * c_sigma, axis=-1)  # sigma_ij^T C_ij sigma_ij, (B, K)
    if normaliser == "thesis":
        return np.sum(c_sigma, axis=1) / (1.0 + np.sum(quad, axis=1))[:, None]
    return np.sum(c_sigma / (1.0 + quad)[..., None], axis=1)


def normalised_tracking(x: LocalInputs, g: LocalGains) -> FloatArray:
    """C_i^e e_i / (1 + e_i^T C_i^e e_i), world frame, (B, 2)."""
    ce = g.c_e * x.e
    return ce / (1.0 + np.sum(x.e * ce, axis=-1))[:, None]


def _saturated_law(
    x: LocalInputs, u_world: FloatArray, alpha: Saturation, beta: Saturation
) -> tuple[FloatArray, FloatArray]:
    xi, chi = rotate_inverse(x.theta, u_world).T  # (4.41): [xi, chi] = R^T(theta_i) (...)
    v = x.v_d + alpha(xi)  # (4.42)
    # (4.43), with the stray third entry theta_i^e of the printed vector dropped (docs/theory.md §1.1).
    sinc_e, cosc_e = sinc_cosc(x.theta_e)
    omega = x.omega_d + beta(x.theta_e) + x.v_d * (xi * cosc_e + chi * sinc_e)
    return v, omega


def saturated(
    x: LocalInputs, g: LocalGains, alpha: Saturation, beta: Saturation, normaliser: Normaliser = "thesis"
) -> tuple[FloatArray, FloatArray]:
    """Saturated tracking and coordination, (4.41)-(4.43) (Theorem 4.2.8).

    [xi_i, chi_i] = R^T(theta_i) (C_i^e e_i / (1 + e_i^T C_i^e e_i) + coupling), v_i = v_i^d + alpha(xi_i),
    omega_i = omega_i^d + beta(theta_i^e) + v_i^d [xi_i chi_i] ((cos th^e - 1)/th^e, sin th^e/th^e).
    """
    u = normalised_tracking(x, g) + normalised_coupling(x, g, normaliser)
    return _saturated_law(x, u, alpha, beta)


def saturated_pure_coordination(
    x: LocalInputs, g: LocalGains, alpha: Saturation, beta: Saturation, normaliser: Normaliser = "thesis"
) -> tuple[FloatArray, FloatArray]:
    """Saturated pure coordination: (4.42, 4.43) with [xi_i, chi_i] from (4.62) (Corollary 4.2.9)."""
    return _saturated_law(x, normalised_coupling(x, g, normaliser), alpha, beta)
