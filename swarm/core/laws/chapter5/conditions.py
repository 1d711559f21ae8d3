"""Conditions of Theorem 5.2.1 and Corollary 5.2.2, checked at the edge.

Each check is a pure function returning None when the condition holds, or a refusal string with
the numbers (robot numbers 1-based, as in the thesis). `check_formation` runs them all and
returns (condition id, message) pairs; the ids are the keys of `CONDITIONS`, usable in a
scenario's allow_violations once the law is wired in (see the package docstring).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm.core.geometry import FloatArray
from swarm.core.graph import is_connected
from swarm.core.laws.chapter5.desired import carlike_desired_states
from swarm.core.laws.saturation import Saturation
from swarm.core.reference import Shape, Trajectory

BoolArray = NDArray[np.bool_]

CONDITIONS: dict[str, str] = {
    "carlike-wheelbase": "l > 0 (5.1)",
    "carlike-positive-gains": (
        "c_i^e > 0 (= 0 for Cor. 5.2.2), c_i^theta > 0, c_i^z > 0, c_ij > 0 on every edge (Thm 5.2.1)"
    ),
    "carlike-symmetric-gains": "c_ij = c_ji on every edge, edges mutual (Thm 5.2.1; the proof's V' needs it)",
    "carlike-feedforward-speed": "v_i^d >= v_min > 0 along the reference (5.8)",
    "carlike-chi": "chi_i C^1, chi(s) s > 0, sup|chi_i| < min v_i^d so that v_i > 0 ((5.19); (5.35) divides by v_i)",
    "carlike-assumption-1": "|phi_i^d| < pi/2 along the reference (Assumption 1), and within the steering stop",
    "carlike-initial-steering": "|phi_i(0)| < pi/2: the model (5.1) is singular at +-pi/2 (and within the stop)",
    "carlike-smooth-reference": "phi_i^d continuous, omega_i^d bounded (Thm 5.2.1): no curvature jumps in the path",
    "carlike-connected-graph": "the communication graph is connected (Corollary 5.2.2, pure coordination)",
    "carlike-speed-bound": "v_bar >= sup v_i^d + sup|chi_i|: the bound on v_i that (5.19) gives by construction",
    "carlike-steering-rate-feedforward": "omega_bar >= sup |omega_i^d|: necessary for even the feedforward (5.4)",
}

#: Below this v_i^d (m/s) the feedforward speed counts as not bounded away from zero.
MIN_FEEDFORWARD_SPEED = 1e-3


def _robots(mask: ArrayLike) -> str:
    return ", ".join(str(int(i) + 1) for i in np.flatnonzero(np.asarray(mask)))


@dataclass(frozen=True)
class ReferenceExtremes:
    """Per robot (N,): min and max v_i^d with the times of the minimum, max |phi_i^d| and its
    time, max |omega_i^d|, sampled densely on the analytic reference over [0, duration]."""

    v_min: FloatArray
    t_v_min: FloatArray
    v_max: FloatArray
    phi_abs_max: FloatArray
    t_phi_abs_max: FloatArray
    steering_rate_abs_max: FloatArray


def reference_extremes(
    trajectory: Trajectory, shape: Shape, wheelbase_m: float, duration_s: float, samples_per_second: float = 200.0
) -> ReferenceExtremes:
    n = max(2, int(math.ceil(duration_s * samples_per_second)) + 1)
    t = np.linspace(0.0, duration_s, n)
    with np.errstate(invalid="ignore", divide="ignore"):  # v^d = 0: heading undefined, phi^d nan (refused)
        d = carlike_desired_states(trajectory, shape, t, wheelbase_m)
    k_v = np.argmin(d.v, axis=0)
    k_phi = np.argmax(np.abs(d.phi), axis=0)
    return ReferenceExtremes(
        v_min=np.min(d.v, axis=0),
        t_v_min=t[k_v],
        v_max=np.max(d.v, axis=0),
        phi_abs_max=np.max(np.abs(d.phi), axis=0),
        t_phi_abs_max=t[k_phi],
        steering_rate_abs_max=np.max(np.abs(d.steering_rate), axis=0),
    )


def check_wheelbase(wheelbase_m: ArrayLike) -> str | None:
    ell = np.atleast_1d(np.asarray(wheelbase_m, dtype=float))
    bad = ~(ell > 0)
    if bad.any():
        return f"the wheelbase l must be > 0 m; robots {_robots(bad)} have l = {ell[bad].tolist()} m"
    return None


def check_positive_gains(
    c_e: ArrayLike, c_theta: ArrayLike, c_z: ArrayLike, c_pair: ArrayLike, adjacency: ArrayLike, pure: bool = False
) -> str | None:
    """Theorem 5.2.1: c_i^e, c_i^theta, c_i^z > 0 and c_ij > 0 on edges; Corollary 5.2.2 (pure): c_i^e = 0."""
    out = []
    for name, vals, law in (("c_theta", c_theta, "Thm 5.2.1"), ("c_z", c_z, "Thm 5.2.1")):
        a = np.atleast_1d(np.asarray(vals, dtype=float))
        bad = ~(a > 0)
        if bad.any():
            out.append(f"{name} must be > 0 ({law}); robots {_robots(bad)} have {a[bad].tolist()}")
    ce = np.atleast_1d(np.asarray(c_e, dtype=float))
    if pure:
        bad = ce != 0
        if bad.any():
            out.append(f"pure coordination (Cor. 5.2.2) has c_e = 0; robots {_robots(bad)} have {ce[bad].tolist()}")
    else:
        bad = ~(ce > 0)
        if bad.any():
            out.append(f"c_e must be > 0 (Thm 5.2.1); robots {_robots(bad)} have {ce[bad].tolist()}")
    cp = np.asarray(c_pair, dtype=float)
    edges = np.asarray(adjacency, dtype=bool)
    bad_e = edges & ~(cp > 0)
    if bad_e.any():
        listed = ", ".join(f"c_{i + 1}{j + 1} = {cp[i, j]:g}" for i, j in np.argwhere(bad_e))
        out.append(f"c_ij must be > 0 on every edge; {listed}")
    return "; ".join(out) if out else None


def check_symmetric_gains(c_pair: ArrayLike, adjacency: ArrayLike) -> str | None:
    """c_ij = c_ji on mutual edges: the step from (5.17) to (5.18) needs it."""
    cp = np.asarray(c_pair, dtype=float)
    edges = np.asarray(adjacency, dtype=bool)
    one_way = edges & ~edges.T
    if one_way.any():
        i, j = np.argwhere(one_way)[0]
        return f"edge {i + 1}->{j + 1} is not mutual: robot {i + 1} couples with {j + 1} but not back"
    asym = edges & (cp != cp.T)
    if asym.any():
        i, j = np.argwhere(np.triu(asym))[0]
        return f"c_ij != c_ji: c_{i + 1}{j + 1} = {cp[i, j]:g} but c_{j + 1}{i + 1} = {cp[j, i]:g}"
    return None


def check_feedforward_speed(ext: ReferenceExtremes, min_speed: float = MIN_FEEDFORWARD_SPEED) -> str | None:
    """(5.8): v_i^d >= v_min > 0 (the theorem states v_i^d > 0; forward driving only)."""
    bad = ~(ext.v_min >= min_speed)
    if bad.any():
        i = int(np.nanargmin(np.where(np.isnan(ext.v_min), -np.inf, ext.v_min)))
        return (
            f"v_i^d must stay >= {min_speed:g} m/s (5.8); it drops to {ext.v_min[i]:.4g} m/s for robot {i + 1} "
            f"at t = {ext.t_v_min[i]:.4g} s (robots {_robots(bad)} affected)"
        )
    return None


def check_chi(chi: Saturation, ext: ReferenceExtremes) -> str | None:
    """(5.19): chi_i continuously differentiable with chi(s) s > 0 and sup |chi_i| < min v_i^d, so v_i > 0."""
    if chi.kind == "clip":
        return "chi must be continuously differentiable ((5.35) uses chi'); kind 'clip' is not: use tanh or atan"
    v_min = float(np.min(ext.v_min))
    if not chi.bound < v_min:  # also refuses nan
        i = int(np.argmin(ext.v_min))
        return (
            f"sup|chi| = {chi.bound:.4g} m/s is not below min v_i^d = {v_min:.4g} m/s (robot {i + 1} at "
            f"t = {ext.t_v_min[i]:.4g} s): v_i = v_i^d + chi can reach 0 and (5.35) divides by v_i"
        )
    return None


def check_assumption_1(ext: ReferenceExtremes, phi_max_rad: float = math.pi / 2) -> str | None:
    """Assumption 1: |phi_i^d| < pi/2, and within a steering stop phi_max if the robots have one."""
    bad = ~(ext.phi_abs_max < phi_max_rad)  # nan (v^d = 0: no heading) counts as failing
    if bad.any():
        i = int(np.argmax(np.where(bad, np.nan_to_num(ext.phi_abs_max, nan=np.inf), -np.inf)))
        return (
            f"|phi_i^d| reaches {ext.phi_abs_max[i]:.6g} rad for robot {i + 1} at t = {ext.t_phi_abs_max[i]:.4g} s, "
            f"not below {phi_max_rad:.6g} rad (Assumption 1 / the steering stop; robots {_robots(bad)})"
        )
    return None


def check_initial_steering(phi0: ArrayLike, phi_max_rad: float = math.pi / 2) -> str | None:
    """|phi_i(0)| < pi/2 (and within the stop): Sections 6.3 and 6.4 print phi_i(0) = pi/2, where (5.1) is singular."""
    ph = np.atleast_1d(np.asarray(phi0, dtype=float))
    bad = ~(np.abs(ph) < phi_max_rad)
    if bad.any():
        return (
            f"|phi_i(0)| must be below {phi_max_rad:.6g} rad (the model (5.1) is singular at pi/2); "
            f"robots {_robots(bad)} start at phi = {ph[bad].tolist()} rad"
        )
    return None


def check_smooth_reference(
    trajectory: Trajectory, shape: Shape, wheelbase_m: float, duration_s: float, tol_rad: float = 1e-9
) -> str | None:
    """phi_i^d continuous: a path of lines and arcs has curvature jumps, so phi^d jumps and omega^d is a Dirac."""
    breaks = [b for b in trajectory.breakpoints(duration_s) if 0 < b < duration_s]
    if not breaks:
        return None
    tb = np.asarray(breaks)
    h = 1e-9 * max(1.0, duration_s)
    before = carlike_desired_states(trajectory, shape, tb - h, wheelbase_m).phi
    after = carlike_desired_states(trajectory, shape, tb + h, wheelbase_m).phi
    jump = np.abs(after - before)
    if np.max(jump) > tol_rad:
        k, i = np.unravel_index(int(np.argmax(jump)), jump.shape)
        return (
            f"phi_i^d jumps by {jump[k, i]:.4g} rad for robot {i + 1} at t = {tb[k]:.4g} s (the path's curvature "
            f"is discontinuous at {int(np.sum(np.max(jump, axis=1) > tol_rad))} breakpoints): omega_i^d is unbounded"
        )
    return None


def check_connected(adjacency: ArrayLike) -> str | None:
    """Corollary 5.2.2 needs a connected communication graph."""
    adj = np.asarray(adjacency, dtype=bool)
    if not is_connected(adj):
        return f"pure coordination (Cor. 5.2.2) needs a connected graph; this one ({adj.shape[0]} robots) is not"
    return None


def check_speed_bound(ext: ReferenceExtremes, chi: Saturation, v_max_m_s: float) -> str | None:
    """|v_i| <= sup v_i^d + sup|chi_i| by construction of (5.19): it fits the actuators if v_bar covers it."""
    need = ext.v_max + chi.bound
    if math.isfinite(v_max_m_s) and np.any(need > v_max_m_s):
        i = int(np.argmax(need))
        return f"v_bar = {v_max_m_s:g} m/s but robot {i + 1} may need sup v^d + sup|chi| = {need[i]:.4g} m/s"
    return None


def check_steering_rate_feedforward(ext: ReferenceExtremes, omega_max_rad_s: float) -> str | None:
    """The feedforward steering rate (5.4) alone must fit the steering-rate limit (necessary only:
    the law's omega_i (5.36) has no a-priori bound)."""
    w = ext.steering_rate_abs_max
    if math.isfinite(omega_max_rad_s) and np.any(w > omega_max_rad_s):
        i = int(np.argmax(w))
        return f"omega_bar = {omega_max_rad_s:g} rad/s but robot {i + 1}'s feedforward omega^d reaches {w[i]:.4g} rad/s"
    return None


def check_formation(
    trajectory: Trajectory,
    shape: Shape,
    wheelbase_m: float,
    c_e: ArrayLike,
    c_theta: ArrayLike,
    c_z: ArrayLike,
    c_pair: ArrayLike,
    adjacency: ArrayLike,
    chi: Saturation,
    duration_s: float,
    phi0: ArrayLike,
    pure: bool = False,
    phi_max_rad: float = math.pi / 2,
    v_max_m_s: float = math.inf,
    omega_max_rad_s: float = math.inf,
    allow: Sequence[str] = (),
) -> list[tuple[str, str]]:
    """Every condition above; (id, message) for each that fails and is not in `allow`."""
    found: list[tuple[str, str | None]] = [
        ("carlike-wheelbase", check_wheelbase(wheelbase_m)),
        ("carlike-positive-gains", check_positive_gains(c_e, c_theta, c_z, c_pair, adjacency, pure)),
        ("carlike-symmetric-gains", check_symmetric_gains(c_pair, adjacency)),
        ("carlike-initial-steering", check_initial_steering(phi0, phi_max_rad)),
        ("carlike-smooth-reference", check_smooth_reference(trajectory, shape, wheelbase_m, duration_s)),
    ]
    if pure:
        found.append(("carlike-connected-graph", check_connected(adjacency)))
    if wheelbase_m > 0:
        ext = reference_extremes(trajectory, shape, wheelbase_m, duration_s)
        found += [
            ("carlike-feedforward-speed", check_feedforward_speed(ext)),
            ("carlike-chi", check_chi(chi, ext)),
            ("carlike-assumption-1", check_assumption_1(ext, phi_max_rad)),
            ("carlike-speed-bound", check_speed_bound(ext, chi, v_max_m_s)),
            ("carlike-steering-rate-feedforward", check_steering_rate_feedforward(ext, omega_max_rad_s)),
        ]
    return [(cid, msg) for cid, msg in found if msg is not None and cid not in allow]


__all__ = [
    "CONDITIONS",
    "MIN_FEEDFORWARD_SPEED",
    "ReferenceExtremes",
    "check_assumption_1",
    "check_chi",
    "check_connected",
    "check_feedforward_speed",
    "check_formation",
    "check_initial_steering",
    "check_positive_gains",
    "check_smooth_reference",
    "check_speed_bound",
    "check_steering_rate_feedforward",
    "check_symmetric_gains",
    "check_wheelbase",
    "reference_extremes",
]
