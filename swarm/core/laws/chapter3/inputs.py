"""Robot-frame errors (3.5), their rates (3.6), and what every Chapter 3 law takes.

Arrays carry a leading batch axis B and, for neighbour data, K slots, as in Chapter 4
(swarm.core.laws.inputs): a slot with zero pair gains contributes nothing, so padding is exact.
An error is the triple (x_i^e, y_i^e, theta_i^e) on a trailing axis of 3, in that order; gains
are ordered the same way, (c^x, c^y, c^theta).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from swarm.core.geometry import FloatArray, rotate_inverse, wrap_angle


def robot_frame_errors(q: ArrayLike, p_d: ArrayLike, theta_d: ArrayLike) -> FloatArray:
    """(3.5): (x^e, y^e) = R^T(theta_i) (p_i^d - p_i), theta^e = theta_i^d - theta_i wrapped to (-pi, pi].

    q (..., 3) = (x, y, theta), p_d (..., 2), theta_d (...) -> (..., 3).
    """
    q = np.asarray(q, dtype=float)
    xy = rotate_inverse(q[..., 2], np.asarray(p_d, dtype=float) - q[..., :2])
    th = wrap_angle(np.asarray(theta_d, dtype=float) - q[..., 2])
    return np.concatenate((xy, th[..., None]), axis=-1)


def error_rates(error: ArrayLike, v: ArrayLike, omega: ArrayLike, v_d: ArrayLike, omega_d: ArrayLike) -> FloatArray:
    """(3.6), Kanayama's error dynamics, for actual (v, omega) and feedforward (v^d, omega^d):

    x^e' = omega y^e - v + v^d cos theta^e,  y^e' = -omega x^e + v^d sin theta^e,  theta^e' = omega^d - omega.
    """
    e = np.asarray(error, dtype=float)
    v, w = np.asarray(v, dtype=float), np.asarray(omega, dtype=float)
    v_d, w_d = np.asarray(v_d, dtype=float), np.asarray(omega_d, dtype=float)
    x, y, th = e[..., 0], e[..., 1], e[..., 2]
    return np.stack((w * y - v + v_d * np.cos(th), -w * x + v_d * np.sin(th), w_d - w), axis=-1)


@dataclass(frozen=True)
class CascadeInputs:
    """Robot i's error (3.5) and feedforward (3.4), and its neighbours' errors (3.5), each in its own frame.

    error: (B, 3); v_d, omega_d: (B,); error_nbr: (B, K, 3).
    """

    error: FloatArray
    v_d: FloatArray
    omega_d: FloatArray
    error_nbr: FloatArray


@dataclass(frozen=True)
class CascadeGains:
    """Tracking gains c = (c_i^x, c_i^y, c_i^theta) and coupling gains c_pair[k] = (c~_ij^x, c~_ij^y, c~_ij^theta).

    c: (B, 3); c_pair: (B, K, 3). (3.38) ignores the y entries.
    """

    c: FloatArray
    c_pair: FloatArray


def coupled_feedback(own: FloatArray, nbr: FloatArray, g: CascadeGains) -> FloatArray:
    """c_i^nu s_i + sum_j c~_ij^nu (s_i - s_j) for nu = x, y, theta: own (B, 3), nbr (B, K, 3) -> (B, 3).

    Linear in s, so it serves the errors of (3.7) and, with s their rates, the derivative in (3.28).
    """
    return g.c * own + np.sum(g.c_pair * (own[:, None, :] - nbr), axis=1)
