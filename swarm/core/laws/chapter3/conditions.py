"""The conditions of Theorems 3.2.1, 3.2.7 and 3.2.10 as pure checks: a refusal with the numbers, or None.

Gains are given for the whole formation: c (N, 3) = (c_i^x, c_i^y, c_i^theta) and c_pair (N, N, 3)
with c_pair[i, j] = (c~_ij^x, c~_ij^y, c~_ij^theta), zero where j is not a neighbour of i (robot
numbers in the messages are 1-based). Each refusal starts with a condition id in brackets, for
a scenario's allowances. "c~_ij^nu != 0 iff j in N_i for every nu" together with symmetric
c~^x makes the graph undirected, so an edge must carry every gain its law uses.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from swarm.core.geometry import FloatArray
from swarm.core.laws.chapter3.saturated import saturated_input_bounds
from swarm.core.laws.saturation import Saturation

_AXES = ("x", "y", "theta")


def _robots(mask: ArrayLike) -> str:
    return ", ".join(str(int(i) + 1) for i in np.flatnonzero(mask))


def _gain_refusals(
    c: FloatArray, c_pair: FloatArray, used: tuple[int, ...], symmetric: tuple[int, ...], theorem: str
) -> list[str]:
    out: list[str] = []
    n = c.shape[0]
    if c.shape != (n, 3) or c_pair.shape != (n, n, 3):
        return [f"[shape] gains must be c (N, 3) and c_pair (N, N, 3); got {c.shape} and {c_pair.shape}"]
    for a in used:
        bad = ~(c[:, a] > 0)
        if bad.any():
            out.append(
                f"[positive-gains] c_i^{_AXES[a]} must be > 0 ({theorem}); "
                f"robots {_robots(bad)} have {c[bad, a].tolist()}"
            )
    if np.any(np.diagonal(c_pair, axis1=0, axis2=1) != 0):
        out.append(
            f"[self-coupling] c~_ii must be 0; robots {_robots(np.any(np.diagonal(c_pair, 0, 0, 1) != 0, axis=0))}"
        )
    edge = np.any(c_pair[..., list(used)] != 0, axis=-1) | np.any(
        c_pair[..., list(used)].transpose(1, 0, 2) != 0, axis=-1
    )
    np.fill_diagonal(edge, False)
    for a in used:
        bad = edge & ~(c_pair[..., a] > 0)
        for i, j in np.argwhere(bad)[:3]:
            out.append(
                f"[positive-gains] c~_{i + 1}{j + 1}^{_AXES[a]} = {c_pair[i, j, a]:g} on edge {i + 1}-{j + 1}: every "
                f"gain of an edge must be > 0, and zero iff the robots are not neighbours ({theorem})"
            )
    for a in symmetric:
        asym = edge & (c_pair[..., a] != c_pair[..., a].T)
        for i, j in np.argwhere(np.triu(asym))[:3]:
            out.append(
                f"[symmetric-gains] c~_{i + 1}{j + 1}^{_AXES[a]} = {c_pair[i, j, a]:g} but "
                f"c~_{j + 1}{i + 1}^{_AXES[a]} = {c_pair[j, i, a]:g}: {theorem} needs them equal"
            )
    return out


def _join(refusals: list[str]) -> str | None:
    return "; ".join(refusals) if refusals else None


def check_kinematic_gains(c: ArrayLike, c_pair: ArrayLike) -> str | None:
    """Theorem 3.2.1 for (3.7): c^x, c^y, c^theta > 0, c~ > 0 on edges (0 off them), c~^x and c~^y symmetric.

    c~^theta need not be symmetric: C^theta (3.11) is diagonally dominant with positive diagonal,
    so Gershgorin (3.13) still puts its eigenvalues in the right half-plane. (Remark 3.2.3:
    c^y > -1 would do for the proof; the theorem asks c^y > 0 and so does this check.)
    """
    c, p = np.asarray(c, dtype=float), np.asarray(c_pair, dtype=float)
    return _join(_gain_refusals(c, p, (0, 1, 2), (0, 1), "Theorem 3.2.1"))


def check_dynamic_gains(
    c: ArrayLike, c_pair: ArrayLike, c_vx: ArrayLike, c_vv: ArrayLike, c_omega: ArrayLike
) -> str | None:
    """Theorem 3.2.7 for (3.28): the kinematic conditions of Theorem 3.2.1 and c^vx, c^vv, c^omega > 0."""
    c, p = np.asarray(c, dtype=float), np.asarray(c_pair, dtype=float)
    out = _gain_refusals(c, p, (0, 1, 2), (0, 1), "Theorem 3.2.7")
    for name, value in (("c^vx", c_vx), ("c^vv", c_vv), ("c^omega", c_omega)):
        arr = np.broadcast_to(np.asarray(value, dtype=float), (c.shape[0],))
        bad = ~(arr > 0)
        if bad.any():
            out.append(
                f"[positive-gains] {name} must be > 0 (Theorem 3.2.7); robots {_robots(bad)} have {arr[bad].tolist()}"
            )
    return _join(out)


def check_saturated(
    c: ArrayLike,
    c_pair: ArrayLike,
    alpha: Saturation,
    gamma: Saturation,
    v_star: ArrayLike,
    omega_star: ArrayLike,
    v_max: ArrayLike,
    omega_max: ArrayLike,
) -> str | None:
    """Theorem 3.2.10 for (3.38): c^x, c^theta > 0, c~^x, c~^theta > 0 on edges and symmetric,
    feasibility (3.39) v* < v_bar, (3.40) omega* < omega_bar, and the gain bounds (3.43), (3.44)."""
    c, p = np.asarray(c, dtype=float), np.asarray(c_pair, dtype=float)
    out = _gain_refusals(c, p, (0, 2), (0, 2), "Theorem 3.2.10")
    if out and out[0].startswith("[shape]"):
        return _join(out)
    n = c.shape[0]
    b = saturated_input_bounds(c, p, alpha, gamma, v_star, omega_star, v_max, omega_max)
    v_star, w_star = np.broadcast_to(v_star, (n,)), np.broadcast_to(omega_star, (n,))
    v_max, w_max = np.broadcast_to(v_max, (n,)), np.broadcast_to(omega_max, (n,))
    for i in range(n):
        for cond, star, top, need, bar, a, sym in (
            (("3.39", "3.43"), v_star[i], v_max[i], b.v_bound[i], alpha.bound, 0, "v"),
            (("3.40", "3.44"), w_star[i], w_max[i], b.omega_bound[i], gamma.bound, 2, "omega"),
        ):
            if not star < top:
                out.append(f"[{cond[0]}] robot {i + 1}: {sym}* = {star:.4g} is not below {sym}_bar = {top:.4g}")
            elif not need <= top:
                ax, sat = _AXES[a], "alpha" if a == 0 else "gamma"
                own, pairs = abs(c[i, a]), np.abs(p[i, :, a]).sum()
                out.append(
                    f"[{cond[1]}] robot {i + 1}: {sym}* + {sat}_bar (c^{ax} + 2 sum_j c~^{ax}) = {star:.4g} + "
                    f"{bar:.4g} * ({own:.4g} + 2 * {pairs:.4g}) = {need:.4g} > {sym}_bar = {top:.4g}"
                )
    return _join(out)


def check_feedforward(
    t: ArrayLike,
    v_d: ArrayLike,
    omega_d: ArrayLike,
    window_s: float,
    min_speed_m_s: float = 1e-3,
    min_excitation: float = 1e-4,
) -> str | None:
    """v_i^d nonzero and omega_i^d persistently exciting (Definition A.2), on samples t (T,), v_d, omega_d (T, N).

    PE is checked per robot: min over windows [t, t + window_s] of the integral of (omega_i^d)^2
    must reach min_excitation (rad^2/s). Read literally, Definition A.2 for the vector
    col(omega_1^d, ..., omega_N^d) asks the window integral of W W^T to be positive definite,
    which fails whenever two robots share omega^d (any rigid formation on a circle); the proof's
    observability argument uses each robot's own omega_i^d, which is the reading checked here.
    Straight lines (omega^d = 0) are refused: Remark 3.2.6 leaves them to a relaxed condition.
    """
    t = np.asarray(t, dtype=float)
    v, w = np.atleast_2d(np.asarray(v_d, dtype=float)), np.atleast_2d(np.asarray(omega_d, dtype=float))
    out: list[str] = []
    v_min = np.min(np.abs(v), axis=0)
    slow = v_min < min_speed_m_s
    if slow.any():
        out.append(
            f"[feedforward-speed] |v_i^d| drops to {v_min[slow].min():.3g} m/s (< {min_speed_m_s:g}) for robots "
            f"{_robots(slow)}: Theorems 3.2.1, 3.2.7, 3.2.10 need v_i^d nonzero"
        )
    if t[-1] - t[0] < window_s:
        out.append(
            f"[persistent-excitation] the samples span {t[-1] - t[0]:.3g} s, less than the window {window_s:g} s"
        )
        return _join(out)
    cum = np.concatenate(
        (np.zeros((1, w.shape[1])), np.cumsum(0.5 * (w[1:] ** 2 + w[:-1] ** 2) * np.diff(t)[:, None], axis=0))
    )
    starts = t[t <= t[-1] - window_s]
    ends = np.stack([np.interp(starts + window_s, t, cum[:, i]) for i in range(w.shape[1])], axis=1)
    excitation = ends - cum[: starts.size]
    worst = np.min(excitation, axis=0)
    weak = worst < min_excitation
    if weak.any():
        i = int(np.flatnonzero(weak)[0])
        at = starts[int(np.argmin(excitation[:, i]))]
        out.append(
            f"[persistent-excitation] the integral of (omega_i^d)^2 over {window_s:g} s drops to {worst[i]:.3g} "
            f"rad^2/s (< {min_excitation:g}) for robots {_robots(weak)} (robot {i + 1} from t = {at:.3g} s): "
            "Theorems 3.2.1, 3.2.7, 3.2.10 need omega_i^d persistently exciting (Definition A.2)"
        )
    return _join(out)
