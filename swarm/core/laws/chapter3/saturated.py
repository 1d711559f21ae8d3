"""The saturated cascaded law (3.38) of Theorem 3.2.10, and its input bounds (3.52)/(3.53)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm.core.geometry import FloatArray
from swarm.core.laws.chapter3.inputs import CascadeGains, CascadeInputs, coupled_feedback
from swarm.core.laws.saturation import Saturation


def saturated_cascade(
    x: CascadeInputs, g: CascadeGains, alpha: Saturation, gamma: Saturation
) -> tuple[FloatArray, FloatArray]:
    """(3.38), the y^e-free law (3.37) with its errors passed through saturation functions:

    v_i = v_i^d + c_i^x alpha(x_i^e) + sum_j c~_ij^x (alpha(x_i^e) - alpha(x_j^e))
    omega_i = omega_i^d + c_i^theta gamma(theta_i^e) + sum_j c~_ij^theta (gamma(theta_i^e) - gamma(theta_j^e))

    The y entries of the gains are not used (the thesis leaves a saturated law with y^e terms open).
    """
    own = np.stack((alpha(x.error[:, 0]), np.zeros_like(x.v_d), gamma(x.error[:, 2])), axis=-1)
    nbr = np.stack((alpha(x.error_nbr[..., 0]), np.zeros(x.error_nbr.shape[:2]), gamma(x.error_nbr[..., 2])), axis=-1)
    u = coupled_feedback(own, nbr, g)
    return x.v_d + u[:, 0], x.omega_d + u[:, 2]


@dataclass(frozen=True)
class SaturatedInputBounds:
    """Per robot: the right-hand sides of (3.52)/(3.53) and whether they lie within v_bar, omega_bar.

    v_ok is (3.39) v* < v_bar with (3.43) v_bound <= v_bar; omega_ok likewise (3.40) with (3.44).
    """

    v_bound: FloatArray  # v_i^* + alpha_bar (c_i^x + 2 sum_j c~_ij^x)
    omega_bound: FloatArray  # omega_i^* + gamma_bar (c_i^theta + 2 sum_j c~_ij^theta)
    v_ok: NDArray[np.bool_]
    omega_ok: NDArray[np.bool_]


def saturated_input_bounds(
    c: ArrayLike,
    c_pair: ArrayLike,
    alpha: Saturation,
    gamma: Saturation,
    v_star: ArrayLike,
    omega_star: ArrayLike,
    v_max: ArrayLike,
    omega_max: ArrayLike,
) -> SaturatedInputBounds:
    """(3.52), (3.53) for a formation: c (N, 3), c_pair (N, N, 3) (or (N, K, 3) slots), the rest (N,) or scalars.

    |v_i| <= v_i^* + alpha_bar (c_i^x + 2 sum_j c~_ij^x) by the triangle inequality on (3.38)
    (|alpha| <= alpha_bar); the bound is the supremum, approached when alpha(x_i^e) -> alpha_bar
    and every alpha(x_j^e) -> -alpha_bar, so it cannot be tightened without more knowledge.
    """
    c, c_pair = np.asarray(c, dtype=float), np.asarray(c_pair, dtype=float)
    v_star, w_star = np.asarray(v_star, dtype=float), np.asarray(omega_star, dtype=float)
    v_max, w_max = np.asarray(v_max, dtype=float), np.asarray(omega_max, dtype=float)
    v_bound = v_star + alpha.bound * (np.abs(c[:, 0]) + 2.0 * np.abs(c_pair[..., 0]).sum(axis=1))
    w_bound = w_star + gamma.bound * (np.abs(c[:, 2]) + 2.0 * np.abs(c_pair[..., 2]).sum(axis=1))
    return SaturatedInputBounds(
        v_bound=v_bound,
        omega_bound=w_bound,
        v_ok=(v_star < v_max) & (v_bound <= v_max),
        omega_ok=(w_star < w_max) & (w_bound <= w_max),
    )
