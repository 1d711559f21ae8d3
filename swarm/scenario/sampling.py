"""The sampled-data limit of the Chapter 3 and Chapter 5 laws and of mixed formations: an estimate.

Not a theorem: dt below 2 Re(-lambda) / |lambda|^2 for every eigenvalue lambda of the linearised
error dynamics (the forward-Euler map x + dt A x of the zero-order-hold loop; for real lambda it is
Chapter 4's 2 / lambda_max, swarm.core.stability), with omega^d frozen at 0 and at its largest
|omega^d|:

- Chapter 3: X' = -C^x X + Omega (C^y + I) Y, Y' = -Omega X (3.8) (the saturated law: alpha'(0) C^x
  and no C^y), with V^e' = C^vx X - C^vv V^e for (3.28); Theta' = -C^theta Theta (gamma'(0) C^theta;
  (3.28): with Omega^e' = -C^omega Omega^e), C^nu the coupling matrices of (3.9)-(3.11).
- Chapter 4 and 5 robots together: per world axis -K (C^e + L^sigma) with K the robots' slopes
  (1, alpha'(0), chi'(0)); a car-like's heading and backstepping errors (theta^e, z) obey
  [[-c^theta, 1/l], [-1/l, -c^z]], a unicycle's heading -c^theta (or -beta'(0)).
"""

from __future__ import annotations

import math

import numpy as np

from swarm.core.graph import laplacian
from swarm.core.laws.chapter3.lyapunov import coupling_matrix
from swarm.core.stability import StabilityLimit
from swarm.scenario.chapters import cascade_gains
from swarm.scenario.model import Scenario
from swarm.scenario.plants import CarLikePlant, robot_laws, robot_plants
from swarm.scenario.violations import reference_samples, worst_adjacency


def _euler_limit(a: np.ndarray) -> tuple[float, float]:
    """(dt_max, |lambda| of the binding eigenvalue) of x' = A x sampled as x + dt A x."""
    lam = np.linalg.eigvals(a)
    decay = -lam.real
    ok = (decay > 1e-12) & (np.abs(lam) > 1e-12)
    if not ok.any():
        return math.inf, 0.0
    dts = 2.0 * decay[ok] / np.abs(lam[ok]) ** 2
    k = int(np.argmin(dts))
    return float(dts[k]), float(np.abs(lam[ok][k]))


def general_stability_limit(s: Scenario) -> StabilityLimit:
    """The estimate of the module docstring, for the Chapter 3 and Chapter 5 laws and mixed formations
    (none for a plug-in law: its dynamics are its own)."""
    laws = robot_laws(s)
    if any(law.chapter == 0 for law in laws):
        return StabilityLimit(math.inf, 0.0, "none: a plug-in law, no estimate")
    g = s.formation_gains()
    n = s.size
    _, _, w_d = reference_samples(s, 50.0)
    omega_star = float(np.max(np.abs(w_d)))
    limits: dict[str, tuple[float, float]] = {}
    eye, zero = np.eye(n), np.zeros((n, n))
    if laws[0].chapter == 3:
        law = laws[0]
        c, pairs = cascade_gains(s)
        sx = law.alpha.slope_at_zero if law.alpha is not None else 1.0
        st = law.gamma.slope_at_zero if law.gamma is not None else 1.0
        cx, cy, ct = (coupling_matrix(c, pairs, a) for a in range(3))
        for om in (0.0, omega_star):
            w = om * eye
            if law.name == "cascade-saturated":
                a = np.block([[-sx * cx, w], [-w, zero]])
            elif law.name == "cascade-dynamic":
                cvx, cvv = (
                    np.diag(np.broadcast_to(np.asarray(x, dtype=float), (n,))) for x in (s.gains.c_vx, s.gains.c_vv)
                )
                a = np.block([[-cx, w @ (cy + eye), -eye], [-w, zero, zero], [cvx, zero, -cvv]])
            else:
                a = np.block([[-cx, w @ (cy + eye)], [-w, zero]])
            limits[f"position (omega^d = {om:.3g})"] = _euler_limit(a)
        heading = -st * ct
        if law.name == "cascade-dynamic":
            cw = np.diag(np.broadcast_to(np.asarray(s.gains.c_omega, dtype=float), (n,)))
            heading = np.block([[-ct, -eye], [zero, -cw]])
        limits["heading"] = _euler_limit(heading)
    else:
        adj = worst_adjacency(s)
        slope = np.array([law.position_slope for law in laws])
        for axis, name in ((0, "position x"), (1, "position y")):
            w = g.pair_sigma[..., axis] * adj
            m = np.diag(g.c_e[:, axis]) + laplacian(0.5 * (w + w.T))
            limits[name] = _euler_limit(-np.diag(slope) @ m)
        c_z = np.broadcast_to(np.asarray(s.gains.c_z if s.gains.c_z is not None else 0.0, dtype=float), (n,))
        for i, (law, plant) in enumerate(zip(laws, robot_plants(s), strict=True)):
            if isinstance(plant, CarLikePlant):
                ell = plant.wheelbase_m
                block = np.array([[-g.c_theta[i], 1 / ell], [-1 / ell, -c_z[i]]])
            else:
                block = -np.atleast_2d(law.heading_slope(g.c_theta[i : i + 1]))
            limits[f"heading (robot {i + 1})"] = min(
                limits.get(f"heading (robot {i + 1})", (math.inf, 0.0)), _euler_limit(block)
            )
    channel = min(limits, key=lambda k: limits[k][0])
    dt_max, lam = limits[channel]
    return StabilityLimit(dt_max, 2.0 / dt_max if math.isfinite(dt_max) else lam, f"{channel}, estimate")
