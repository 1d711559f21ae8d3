"""Planar geometry shared by the laws, the plant and the references.

Everything here is vectorised: angles of any shape, vectors with a trailing axis of 2.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: Below this |x| the series of sin(x)/x and (1 - cos x)/x are used (error < 1e-17).
_SERIES_BELOW = 1e-4


def wrap_angle(angle: ArrayLike) -> FloatArray:
    """Wrap angles to (-pi, pi]."""
    a = np.asarray(angle, dtype=float)
    wrapped = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    return np.where(wrapped == -np.pi, np.pi, wrapped)


def _near_zero(x: ArrayLike) -> tuple[FloatArray, NDArray[np.bool_], FloatArray, FloatArray]:
    """x as floats, where it is within the series' range, x with those entries set to 1, and x^2."""
    x = np.asarray(x, dtype=float)
    small = np.abs(x) < _SERIES_BELOW
    return x, small, np.where(small, 1.0, x), x * x


def _sinc_of(x: FloatArray, small: NDArray[np.bool_], safe: FloatArray, x2: FloatArray) -> FloatArray:
    return np.where(small, 1.0 - x2 / 6.0 + x2 * x2 / 120.0, np.sin(safe) / safe)


def _cosc_of(x: FloatArray, small: NDArray[np.bool_], safe: FloatArray, x2: FloatArray) -> FloatArray:
    # -2 sin^2(x/2)/x avoids the cancellation in cos(x) - 1 for moderate x too.
    return np.where(small, -x / 2.0 + x * x2 / 24.0, -2.0 * np.sin(0.5 * safe) ** 2 / safe)


def sinc(x: ArrayLike) -> FloatArray:
    """sin(x)/x, evaluated stably near x = 0 (limit 1, (4.55))."""
    return _sinc_of(*_near_zero(x))


def cosc(x: ArrayLike) -> FloatArray:
    """(cos(x) - 1)/x, evaluated stably near x = 0 (limit 0, (4.55))."""
    return _cosc_of(*_near_zero(x))


def sinc_cosc(x: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """(sinc(x), cosc(x)) from one preparation of x (the plant step and the laws need both every
    tick, and at a few robots numpy's per-call cost is most of it)."""
    near = _near_zero(x)
    return _sinc_of(*near), _cosc_of(*near)


def rotate(theta: ArrayLike, vec: ArrayLike) -> FloatArray:
    """R(theta) @ vec, (2.32), broadcasting theta (...) against vec (..., 2)."""
    th = np.asarray(theta, dtype=float)
    v = np.asarray(vec, dtype=float)
    c, s = np.cos(th), np.sin(th)
    return np.stack((c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]), axis=-1)


def rotate_inverse(theta: ArrayLike, vec: ArrayLike) -> FloatArray:
    """R(theta)^T @ vec: a world-frame vector expressed in the frame at heading theta."""
    th = np.asarray(theta, dtype=float)
    v = np.asarray(vec, dtype=float)
    c, s = np.cos(th), np.sin(th)
    return np.stack((c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1]), axis=-1)


def perp(vec: ArrayLike) -> FloatArray:
    """S @ vec with S = [[0, -1], [1, 0]] (4.5): the vector turned by +90 degrees."""
    v = np.asarray(vec, dtype=float)
    return np.stack((-v[..., 1], v[..., 0]), axis=-1)
