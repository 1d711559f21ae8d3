"""Chapter 3's Lyapunov functions, for formation-wide errors: error (..., N, 3) of (3.5), gains as in conditions.

The proofs are cascade arguments (Corollary B.18), not one Lyapunov function for the whole loop:
each function below is the chapter's for one stage, and is non-increasing on the set where the
thesis uses it (the upper stage z_1 with the lower stage z_2 at zero; z_2 on its own, which is
autonomous in every closed loop).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from swarm.core.geometry import FloatArray


def coupling_matrix(c: ArrayLike, c_pair: ArrayLike, axis: int) -> FloatArray:
    """C^x, C^y or C^theta of (3.9)-(3.11) (axis 0, 1, 2): c_i + sum_j c~_ij on the diagonal, -c~_ij off it."""
    c, p = np.asarray(c, dtype=float)[:, axis], np.asarray(c_pair, dtype=float)[..., axis]
    return np.diag(c + p.sum(axis=1)) - p


def kinematic_tracking_lyapunov(error: ArrayLike, c: ArrayLike, c_pair: ArrayLike) -> FloatArray:
    """(3.15): V = 1/2 (X^e . X^e + Y^e^T (I + C^y) Y^e); V' = -X^e^T C^x X^e (3.16) while Theta^e = 0."""
    e = np.asarray(error, dtype=float)
    x, y = e[..., 0], e[..., 1]
    m = np.eye(x.shape[-1]) + coupling_matrix(c, c_pair, 1)
    return 0.5 * (np.sum(x * x, axis=-1) + np.einsum("...i,ij,...j->...", y, m, y))


def heading_lyapunov(error: ArrayLike) -> FloatArray:
    """V = 1/2 Theta^e . Theta^e: V' = -Theta^T C^theta Theta for (3.18) (symmetric c~^theta), and
    V' = -Theta^T C^theta Gamma <= 0 (3.48) for the saturated law."""
    th = np.asarray(error, dtype=float)[..., 2]
    return 0.5 * np.sum(th * th, axis=-1)


def saturated_tracking_lyapunov(error: ArrayLike) -> FloatArray:
    """V = 1/2 (X^e . X^e + Y^e . Y^e) of Theorem 3.2.10's proof: V' = -X^e^T C^x A <= 0 while Theta^e = 0."""
    e = np.asarray(error, dtype=float)
    return 0.5 * np.sum(e[..., 0] ** 2 + e[..., 1] ** 2, axis=-1)


def dynamic_tracking_lyapunov(
    error: ArrayLike, v_e: ArrayLike, c: ArrayLike, c_pair: ArrayLike, c_vx: ArrayLike
) -> FloatArray:
    """(3.31): V = 1/2 (X.X + Y^T (C^y + I) Y + V^e^T (C^vx)^-1 V^e), v_e = v - v_bar (3.23);
    V' = -X^T C^x X - V^e^T (C^vx)^-1 C^vv V^e (3.32) while Theta^e = 0 and Omega^e = 0."""
    v_e = np.asarray(v_e, dtype=float)
    return kinematic_tracking_lyapunov(error, c, c_pair) + 0.5 * np.sum(v_e * v_e / np.asarray(c_vx), axis=-1)


def dynamic_heading_lyapunov(
    error: ArrayLike, omega_e: ArrayLike, c: ArrayLike, c_pair: ArrayLike, c_omega: ArrayLike
) -> FloatArray:
    """For z_2 of (3.29), Theta' = -C^theta Theta - Omega^e, Omega^e' = -C^omega Omega^e (not in the thesis,
    which argues by the eigenvalues of H (3.33)): W = 1/2 |Theta|^2 + mu/2 |Omega^e|^2 with
    mu = 1 / (2 lambda c), lambda the least eigenvalue of C^theta's symmetric part and c = min c^omega;
    W' <= -lambda |Theta|^2 + |Theta| |Omega^e| - mu c |Omega^e|^2 < 0 off the origin, as 4 lambda mu c = 2 > 1."""
    m = coupling_matrix(c, c_pair, 2)
    lam = float(np.linalg.eigvalsh(0.5 * (m + m.T)).min())
    if lam <= 0:
        raise ValueError(f"C^theta's symmetric part is not positive definite (least eigenvalue {lam:.3g})")
    mu = 1.0 / (2.0 * lam * float(np.min(c_omega)))
    w = np.asarray(omega_e, dtype=float)
    return heading_lyapunov(error) + 0.5 * mu * np.sum(w * w, axis=-1)
