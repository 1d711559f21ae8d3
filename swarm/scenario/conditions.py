"""The theorems' conditions on gains, graphs and actuator bounds, checked at the edge.

Each check yields Violations naming the condition (an id usable in a scenario's
``allow_violations``) and the numbers. ``enforce`` raises unless every violation is allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from swarm.core.geometry import FloatArray
from swarm.core.graph import complete_graph, is_connected
from swarm.core.laws.chapter5 import CONDITIONS as C5_CONDITIONS
from swarm.core.stability import StabilityLimit, formation_stability_limit, local_stability_limit, strongest
from swarm.exceptions import ConditionError
from swarm.scenario import FormationGains, RangeGraph, Scenario
from swarm.scenario.chapters import law_violations, safety_violations
from swarm.scenario.plants import chapter4_only, robot_laws
from swarm.scenario.sampling import general_stability_limit
from swarm.scenario.violations import MIN_FEEDFORWARD_SPEED, feedforward_extremes, symmetric_gains_violation
from swarm.scenario.violations import Violation as Violation  # what check() and enforce() return

#: Condition ids, with what each means.
CONDITIONS: dict[str, str] = {
    "positive-gains": "c_i^theta > 0, C_i^e > 0 (tracking laws), C_ij^sigma > 0 on every edge",
    "symmetric-gains": "C_ij^sigma = C_ji^sigma on every edge (Theorems 4.2.1, 4.2.4, 4.2.8)",
    "angular-sync-gains": "c_ij^theta > 0; c_i^theta > sum_j (c_ij^theta + c_ji^theta)/2 if asymmetric (Cor. 4.2.3)",
    "connected-graph": "the communication graph is connected (Theorem 4.2.7, leader-follower)",
    "feedforward-speed": "v_i^d bounded away from zero (all Chapter 4 theorems)",
    "4.48": "v_bar >= v* + alpha_bar (resp. (4.63))",
    "4.49": "omega_bar >= omega* + beta_bar + 2 v* (sum of square roots of gains), as printed (resp. (4.64))",
    "tight-4.49": "omega_bar >= omega* + beta_bar + v* (sqrt(max c^e) + sqrt(sum_j max c_ij^sigma)) / 2 (swarm)",
    "sampled-stability": "dt < 2 / lambda_max of the zero-order-hold loop (docs/theory.md §4; an estimate for "
    "the Chapter 3 and 5 laws)",
    # Chapter 3 (Theorems 3.2.1, 3.2.7, 3.2.10), with positive-gains, symmetric-gains, feedforward-speed above:
    "self-coupling": "c~_ii = 0 (Chapter 3)",
    "persistent-excitation": "omega_i^d persistently exciting over a 10 s window (Definition A.2; Chapter 3)",
    "3.39": "v_i^* < v_bar (Theorem 3.2.10)",
    "3.40": "omega_i^* < omega_bar (Theorem 3.2.10)",
    "3.43": "v_i^* + alpha_bar (c_i^x + 2 sum_j c~_ij^x) <= v_bar: (3.52) within the limit (Theorem 3.2.10)",
    "3.44": "omega_i^* + gamma_bar (c_i^theta + 2 sum_j c~_ij^theta) <= omega_bar: (3.53) (Theorem 3.2.10)",
    # Chapter 5 and mixed formations, the safety filter:
    **C5_CONDITIONS,
    "mixed-formation": "a mixed formation outside W = 2 V(4.15) + sum z^2 (docs/theory.md §8)",
    "safety-sensing-radius": "R_s >= d_s + 2a + (v_max + v_o) dt: neighbours are first sensed outside the barrier",
    "safety-spacing": "the shape's closest pair is farther apart than the filter keeps robots at rest",
}


@dataclass(frozen=True)
class SaturationBounds:
    """Per-robot sup |v^d|, sup |omega^d| and the right-hand sides of (4.48), (4.49) and the tight bound."""

    v_star: FloatArray
    omega_star: FloatArray
    v_needed: FloatArray  # v* + alpha_bar
    omega_needed_printed: FloatArray
    omega_needed_tight: FloatArray


def worst_case_pairs(s: Scenario, g: FormationGains) -> FloatArray:
    """Pair gains on the edges that can exist: the fixed graph, or every pair for a range graph."""
    if g.adjacency is None:
        return g.pair_sigma * complete_graph(s.size)[..., None]
    return g.pair_sigma


def saturation_bounds(s: Scenario) -> SaturationBounds:
    """Right-hand sides of (4.48)/(4.63), (4.49)/(4.64) and swarm's tighter bound, per robot.

    The tighter bound: |[xi, chi]| <= |C^e e|/(1 + e^T C^e e) + |sum_j C sigma_j|/(1 + sum_j sigma_j^T C sigma_j).
    With z = C^(1/2) e, |C e| <= sqrt(max c^e) |z| and |z|/(1 + |z|^2) <= 1/2; by Cauchy-Schwarz the
    coupling term is <= sqrt(sum_j max c_ij^sigma) / 2 (for the per-edge normaliser, each edge alone:
    sum_j sqrt(max c_ij^sigma) / 2). And |((cos x - 1)/x, sin x / x)| = |sin(x/2)/(x/2)| <= 1. So
    |omega| <= omega* + beta_bar + v* (sqrt(max c^e) + sqrt(sum_j max c_ij^sigma)) / 2.
    """
    law = s.law
    assert law.alpha is not None and law.beta is not None
    g = s.formation_gains()
    pairs = worst_case_pairs(s, g)
    v_star, w_star, _ = feedforward_extremes(s)
    c_e = g.c_e if law.tracks else np.zeros_like(g.c_e)
    printed_sum = np.sqrt(c_e).sum(axis=1) + np.sqrt(pairs).sum(axis=(1, 2))
    pair_max = pairs.max(axis=2)  # max(c^x, c^y) per pair
    if law.normaliser == "thesis":
        coupling = np.sqrt(pair_max.sum(axis=1))
    else:
        coupling = np.sqrt(pair_max).sum(axis=1)
    tight_sum = 0.5 * (np.sqrt(c_e.max(axis=1)) + coupling)
    a_bar, b_bar = law.alpha.bound, law.beta.bound
    return SaturationBounds(
        v_star=v_star,
        omega_star=w_star,
        v_needed=v_star + a_bar,
        omega_needed_printed=w_star + b_bar + 2.0 * v_star * printed_sum,
        omega_needed_tight=w_star + b_bar + v_star * tight_sum,
    )


def stability_limit(s: Scenario) -> StabilityLimit:
    """The formation's sampled-data limit; a range graph is taken at its densest (all pairs). For the
    Chapter 3 and 5 laws and mixed formations, an estimate (swarm.scenario.chapters)."""
    if not chapter4_only(s):
        return general_stability_limit(s)
    g = s.formation_gains()
    law = s.law
    if isinstance(s.graph, RangeGraph) and s.graph.max_degree is not None:
        return degree_bounded_stability_limit(s, g, s.graph.max_degree)
    return formation_stability_limit(
        g.c_e,
        worst_case_pairs(s, g),
        law.heading_slope(g.c_theta),
        g.pair_theta if g.adjacency is not None else g.pair_theta * complete_graph(s.size),
        position_slope=law.position_slope,
        heading_sync=law.name == "angular-synchronisation",
    )


def robot_stability_limit(s: Scenario, g: FormationGains, i: int, k: int | None = None) -> tuple[StabilityLimit, int]:
    """Robot i's own Gershgorin row bound from its gains: over every robot it may couple with
    (its fixed-graph neighbours, or all for a range graph), or its k strongest pairs if at most k
    at once. Returns the bound and the neighbour count it assumed."""
    law = s.law
    others = np.arange(s.size) != i
    may = others if g.adjacency is None else g.adjacency[i] & others
    pair, theta = g.pair_sigma[i][may], g.pair_theta[i][may]
    count = int(may.sum())
    if k is not None and k < count:
        pair, theta, count = strongest(pair, k), strongest(theta, k), k
    lim = local_stability_limit(
        g.c_e[i],
        pair,
        float(law.heading_slope(g.c_theta)[i]),
        theta,
        position_slope=law.position_slope,
        heading_sync=law.name == "angular-synchronisation",
    )
    return lim, count


def degree_bounded_stability_limit(s: Scenario, g: FormationGains, k: int) -> StabilityLimit:
    """Every graph with at most k neighbours per robot: the worst robot's Gershgorin row bound."""
    return min((robot_stability_limit(s, g, i, k)[0] for i in range(s.size)), key=lambda lim: lim.dt_max_s)


def check(s: Scenario) -> list[Violation]:
    """Every condition the scenario's laws need, with the numbers where one fails."""
    if chapter4_only(s):
        out = _chapter4(s)
    else:
        out = law_violations(s)
        lim = stability_limit(s)
        if s.dt_s >= lim.dt_max_s:
            out.append(_sampled(s, lim))
    return out + safety_violations(s)


def _sampled(s: Scenario, lim: StabilityLimit) -> Violation:
    return Violation(
        "sampled-stability",
        f"dt = {s.dt_s * 1e3:.3g} ms is not below the sampled-data limit "
        f"{lim.dt_max_s * 1e3:.3g} ms (2/lambda_max, lambda_max = {lim.lambda_max:.4g} on the "
        f"{lim.channel} channel): use a smaller --dt, smaller gains, or the saturated law",
    )


def _chapter4(s: Scenario) -> list[Violation]:
    """The Chapter 4 laws' conditions (every robot on one Chapter 4 law, unicycles)."""
    out: list[Violation] = []
    g = s.formation_gains()
    law = s.law
    edges = complete_graph(s.size) if g.adjacency is None else g.adjacency

    def ids(mask: NDArray[Any]) -> str:
        return ", ".join(str(int(i) + 1) for i in np.flatnonzero(mask))

    if not law.saturated and np.any(g.c_theta <= 0):
        out.append(Violation("positive-gains", f"c_theta must be > 0; robots {ids(g.c_theta <= 0)} have {g.c_theta}"))
    if law.tracks:
        need = np.ones(s.size, dtype=bool)
        if law.name == "leader-follower" and s.gains.leader is not None:
            need[:] = False
            need[s.gains.leader - 1] = True
        bad = need & np.any(g.c_e <= 0, axis=1)
        if bad.any():
            out.append(
                Violation(
                    "positive-gains", f"c_e = (c^xe, c^ye) must be > 0; robots {ids(bad)} have {g.c_e[bad].tolist()}"
                )
            )
    if s.graph.kind != "range":
        on_edge = g.pair_sigma[edges]
        if on_edge.size and np.any(on_edge <= 0):
            out.append(
                Violation(
                    "positive-gains",
                    "c_sigma must be > 0 on every edge; "
                    f"edges with a zero or negative gain: {_bad_edges(g.pair_sigma, edges)}",
                )
            )
    asym = symmetric_gains_violation(g.pair_sigma, edges)
    if asym is not None:
        out.append(asym)
    if law.name == "angular-synchronisation":
        pt = g.pair_theta
        if np.any(pt[edges] <= 0):
            out.append(Violation("angular-sync-gains", "c_theta_pair must be > 0 on every edge for (4.27)"))
        if np.any(pt[edges] != pt.T[edges]):
            need_theta = 0.5 * (pt + pt.T).sum(axis=1)
            bad = g.c_theta <= need_theta
            if bad.any():
                out.append(
                    Violation(
                        "angular-sync-gains",
                        f"asymmetric c_ij^theta needs c_i^theta > {need_theta[bad]} for robots {ids(bad)}",
                    )
                )
    if (
        law.name == "leader-follower"
        and not isinstance(s.graph, RangeGraph)
        and g.adjacency is not None
        and not is_connected(g.adjacency)
    ):
        out.append(Violation("connected-graph", "leader-follower (Theorem 4.2.7) needs a connected graph"))
    _, _, v_min = feedforward_extremes(s)
    slow = v_min < MIN_FEEDFORWARD_SPEED
    if slow.any():
        out.append(
            Violation(
                "feedforward-speed",
                f"|v_i^d| drops to {v_min[slow].min():.2e} m/s (< "
                f"{MIN_FEEDFORWARD_SPEED}) for robots {ids(slow)}: the theorems need it bounded "
                "away from 0",
            )
        )
    if law.saturated:
        out.extend(_saturation_violations(s))
    lim = stability_limit(s)
    if s.dt_s >= lim.dt_max_s:
        out.append(_sampled(s, lim))
    return out


def _bad_edges(pair_sigma: FloatArray, edges: NDArray[Any]) -> str:
    bad = edges & np.any(pair_sigma <= 0, axis=2)
    return ", ".join(f"{i + 1}-{j + 1}" for i, j in np.argwhere(np.triu(bad)))


def _saturation_violations(s: Scenario) -> list[Violation]:
    b = saturation_bounds(s)
    lim = s.limits.actuator_limits()
    pure = not s.law.tracks
    names = ("4.63", "4.64") if pure else ("4.48", "4.49")
    out = []
    checks = (
        ("4.48", names[0], lim.v_max_m_s, b.v_needed, "v_bar"),
        ("4.49", names[1], lim.omega_max_rad_s, b.omega_needed_printed, "omega_bar"),
        ("tight-4.49", "swarm's tighter bound", lim.omega_max_rad_s, b.omega_needed_tight, "omega_bar"),
    )
    for cid, label, bound, needed, what in checks:
        if math.isfinite(bound) and np.any(needed > bound):
            worst = int(np.argmax(needed))
            out.append(
                Violation(cid, f"({label}) fails: {what} = {bound:g} but robot {worst + 1} needs {needed[worst]:.4g}")
            )
    return out


def enforce(s: Scenario, extra_allowed: tuple[str, ...] = ()) -> list[Violation]:
    """Raise ConditionError for violations the scenario does not allow; return the allowed ones."""
    found = check(s)
    allowed = set(s.allow_violations) | set(extra_allowed)
    refused = [v for v in found if v.condition not in allowed and "all" not in allowed]
    if refused:
        names = ", ".join(sorted({law.name for law in robot_laws(s)}))
        lines = [f"scenario {s.name!r} breaks a condition of its law ({names}):"]
        lines += [f"  [{v.condition}] {v.message}" for v in refused]
        ids = " ".join(sorted({v.condition for v in refused}))
        lines.append(f"  to run it anyway: --allow {ids} (or allow_violations in the scenario)")
        raise ConditionError("\n".join(lines))
    return found
