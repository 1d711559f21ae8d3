"""The conditions of the Chapter 3 and Chapter 5 laws, of mixed formations and of the safety filter,
as Violations (swarm.scenario.conditions calls these; `allow_violations` waives them by id).

- Chapter 3 (Theorems 3.2.1, 3.2.7, 3.2.10; swarm.core.laws.chapter3.conditions): ids
  positive-gains, self-coupling, symmetric-gains, feedforward-speed, persistent-excitation
  (window PE_WINDOW_S), 3.39, 3.40, 3.43, 3.44.
- Chapter 5 (Theorem 5.2.1, Corollary 5.2.2; swarm.core.laws.chapter5.conditions): the
  carlike-* ids, on the car-like robots of the formation.
- Mixed formations: the Chapter 4 robots' own conditions (positive gains, feedforward speed,
  symmetric world-frame gains on every edge) and mixed-formation where the combination lies
  outside the one argument that covers it (docs/theory.md §8).
- [safety]: safety-sensing-radius (a neighbour may be first sensed already inside the barrier)
  and safety-spacing (the formation asks pairs closer than the filter lets them stand).
- sampled-stability for these laws: an estimate from the linearisation (swarm.scenario.sampling).
"""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np

from swarm.core.geometry import FloatArray
from swarm.core.laws import LawConfig
from swarm.core.laws.chapter3 import check_dynamic_gains, check_feedforward, check_kinematic_gains, check_saturated
from swarm.core.laws.chapter5 import conditions as c5
from swarm.scenario.model import Scenario
from swarm.scenario.plants import CarLikePlant, robot_laws, robot_plants
from swarm.scenario.violations import (
    MIN_FEEDFORWARD_SPEED,
    Violation,
    feedforward_extremes,
    reference_samples,
    symmetric_gains_violation,
    worst_adjacency,
)

#: The window (s) of the persistent-excitation check of omega_i^d (Definition A.2).
PE_WINDOW_S = 10.0
#: The Chapter 4 laws whose Lyapunov function (4.15) combines with Chapter 5's (docs/theory.md §8).
QUADRATIC_CHAPTER4 = ("tracking-coordination", "pure-coordination", "leader-follower")


def _split(refusal: str | None) -> list[Violation]:
    """'[id] message; [id] message' -> Violations."""
    out = []
    for part in re.split(r"; (?=\[)", refusal or ""):
        m = re.match(r"\[([^\]]+)\] (.*)", part, re.S)
        if m:
            out.append(Violation(m.group(1), m.group(2)))
    return out


def cascade_gains(s: Scenario) -> tuple[FloatArray, FloatArray]:
    """Chapter 3's c (N, 3) = (c^x, c^y, c^theta) and c~ (N, N, 3) from the scenario's gains (every pair of
    a range graph, the worst case)."""
    g = s.formation_gains()
    adj = worst_adjacency(s)
    c = np.column_stack((g.c_e, g.c_theta))
    pairs = np.concatenate((g.pair_sigma, g.pair_theta[..., None]), axis=-1) * adj[..., None]
    return c, pairs


def chapter3(s: Scenario, law: LawConfig) -> list[Violation]:
    c, pairs = cascade_gains(s)
    t, v_d, w_d = reference_samples(s)
    out = []
    if law.name == "cascade-kinematic":
        out += _split(check_kinematic_gains(c, pairs))
    elif law.name == "cascade-dynamic":
        g = s.gains
        out += _split(check_dynamic_gains(c, pairs, g.c_vx, g.c_vv, g.c_omega))  # type: ignore[arg-type]
    else:
        assert law.alpha is not None and law.gamma is not None
        lim = s.limits.actuator_limits()
        v_star, w_star = np.max(np.abs(v_d), axis=0), np.max(np.abs(w_d), axis=0)
        out += _split(
            check_saturated(c, pairs, law.alpha, law.gamma, v_star, w_star, lim.v_max_m_s, lim.omega_max_rad_s)
        )
    out += _split(check_feedforward(t, v_d, w_d, min(PE_WINDOW_S, s.duration_s)))
    return out


def chapter5(s: Scenario, law: LawConfig, car: np.ndarray) -> list[Violation]:
    """The car-likes' conditions (`car`: their mask); the other robots are given values that pass."""
    assert law.chi is not None
    g = s.formation_gains()
    plants = robot_plants(s)
    ell = np.array([p.wheelbase_m if isinstance(p, CarLikePlant) else np.nan for p in plants])
    stops = [p.phi_max_rad for p in plants if isinstance(p, CarLikePlant)]
    l0, stop = float(ell[car][0]), float(min(stops))
    ell = np.where(car, ell, l0)
    adj = worst_adjacency(s)
    pure = not law.tracks
    c_z = np.broadcast_to(np.asarray(s.gains.c_z if s.gains.c_z is not None else 0.0, dtype=float), (s.size,))
    phi0 = np.array([r.initial[3] if len(r.initial) == 4 else 0.0 for r in s.robots])
    ref = s.reference
    found: list[tuple[str, str | None]] = [
        (
            "carlike-positive-gains",
            c5.check_positive_gains(
                np.where(car, g.c_e[:, 0], 0.0 if pure else 1.0),
                np.where(car, g.c_theta, 1.0),
                np.where(car, c_z, 1.0),
                g.pair_sigma[..., 0],
                adj,
                pure,
            ),
        ),
        ("carlike-symmetric-gains", c5.check_symmetric_gains(g.pair_sigma[..., 0] * adj, adj)),
        ("carlike-initial-steering", c5.check_initial_steering(np.where(car, phi0, 0.0), stop)),
        ("carlike-smooth-reference", c5.check_smooth_reference(ref.trajectory, ref.shape, ell, s.duration_s)),  # type: ignore[arg-type]
    ]
    if pure:
        found.append(("carlike-connected-graph", c5.check_connected(adj)))
    ext = c5.reference_extremes(ref.trajectory, ref.shape, ell, s.duration_s)  # type: ignore[arg-type]
    off = ~car
    ext = replace(
        ext,
        v_min=np.where(off, np.inf, ext.v_min),
        v_max=np.where(off, -np.inf, ext.v_max),
        phi_abs_max=np.where(off, 0.0, ext.phi_abs_max),
        steering_rate_abs_max=np.where(off, 0.0, ext.steering_rate_abs_max),
    )
    lim = s.limits.actuator_limits()
    found += [
        ("carlike-feedforward-speed", c5.check_feedforward_speed(ext)),
        ("carlike-chi", c5.check_chi(law.chi, ext)),
        ("carlike-assumption-1", c5.check_assumption_1(ext, stop)),
        ("carlike-speed-bound", c5.check_speed_bound(ext, law.chi, lim.v_max_m_s)),
        ("carlike-steering-rate-feedforward", c5.check_steering_rate_feedforward(ext, lim.omega_max_rad_s)),
    ]
    return [Violation(cid, msg) for cid, msg in found if msg is not None]


def mixed(s: Scenario, uni: np.ndarray, law4: LawConfig) -> list[Violation]:
    """The Chapter 4 robots' conditions in a formation with car-likes (`uni`: their mask)."""
    g = s.formation_gains()
    adj = worst_adjacency(s)
    out = []
    ids = lambda m: ", ".join(str(int(i) + 1) for i in np.flatnonzero(m))  # noqa: E731
    bad = uni & ~(g.c_theta > 0)
    if bad.any():
        out.append(Violation("positive-gains", f"c_theta must be > 0; robots {ids(bad)} have {g.c_theta[bad]}"))
    if law4.tracks and law4.name != "leader-follower":
        bad = uni & np.any(g.c_e <= 0, axis=1)
        if bad.any():
            out.append(Violation("positive-gains", f"c_e must be > 0; robots {ids(bad)} have {g.c_e[bad].tolist()}"))
    asym = symmetric_gains_violation(g.pair_sigma, adj)
    if asym is not None:
        out.append(asym)
    _, _, v_min = feedforward_extremes(s)
    slow = uni & (v_min < MIN_FEEDFORWARD_SPEED)
    if slow.any():
        out.append(
            Violation(
                "feedforward-speed",
                f"|v_i^d| drops to {v_min[slow].min():.2e} m/s for robots "
                f"{ids(slow)}: the theorems need it bounded away from 0",
            )
        )
    if law4.name not in QUADRATIC_CHAPTER4:
        out.append(
            Violation(
                "mixed-formation",
                f"law {law4.name!r} with car-likes: W = 2 V(4.15) + sum z_i^2 is "
                "non-increasing only for (4.13, 4.14) / (4.33, 4.34) unicycles with Chapter 5 "
                "car-likes (docs/theory.md §8); nothing covers this combination",
            )
        )
    return out


def law_violations(s: Scenario) -> list[Violation]:
    """Every condition of a formation that is not 'Chapter 4 laws on unicycles'."""
    laws = robot_laws(s)
    chapter = np.array([law.chapter for law in laws])  # 0: a plug-in law, which has no conditions here
    builtin = [law if isinstance(law, LawConfig) else LawConfig() for law in laws]
    out: list[Violation] = []
    if (chapter == 3).all():
        out += chapter3(s, builtin[0])
    car = chapter == 5
    if car.any():
        out += chapter5(s, next(law for law in builtin if law.chapter == 5), car)
    uni = chapter == 4
    if uni.any():
        out += mixed(s, uni, next(law for law, ch in zip(builtin, chapter, strict=True) if ch == 4))
    return out


def safety_violations(s: Scenario) -> list[Violation]:
    if s.safety is None:
        return []
    cfg, lim, dt = s.safety.config(), s.limits.actuator_limits(), s.dt_s
    out = []
    need = cfg.min_sensing_radius_m(lim, dt)
    if cfg.sensing_radius_m < need:
        out.append(
            Violation(
                "safety-sensing-radius",
                f"sensing_radius_m = {cfg.sensing_radius_m:g} m is below "
                f"d_s + 2a + (v_max + v_o) dt = {need:.4g} m: a neighbour may be first sensed inside "
                "the barrier, where the filter guarantees nothing",
            )
        )
    t = np.linspace(0.0, s.duration_s, max(2, int(s.duration_s * 20) + 1))
    l = s.reference.shape.evaluate(t).l
    n = s.size
    if n > 1:
        d = np.linalg.norm(l[:, :, None, :] - l[:, None, :, :], axis=-1) + np.where(np.eye(n, dtype=bool), np.inf, 0)
        closest = float(d.min())
        eps = cfg.sampling_margin_m(lim, dt)
        rest = cfg.safety_distance_m + 2 * cfg.lookahead_m + (cfg.neighbour_speed(lim) * dt + eps) / cfg.gamma
        if closest < rest:
            k, i, j = np.unravel_index(int(np.argmin(d)), d.shape)
            out.append(
                Violation(
                    "safety-spacing",
                    f"the shape puts robots {i + 1} and {j + 1} {closest:.4g} m apart "
                    f"(t = {t[k]:.3g} s) but at rest the filter keeps pairs at least d_s + 2a + "
                    f"(v_o dt + eps)/gamma = {rest:.4g} m apart: the filter and the law would fight",
                )
            )
    return out
