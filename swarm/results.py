"""The results format every recorder shares: the simulator (swarm.sim) and the supervisor
(swarm.runtime.recording) write it, the reports and comparisons (swarm.io) read it. It sits
below both writers: it imports only swarm.core and swarm.scenario.

DIR/trajectory.csv  t,agent,x,y,theta,x_d,y_d,theta_d,e_x,e_y,theta_e,v,omega (one row per robot per sample;
                    v, omega as applied to the plant)
DIR/summary.json    scenario, law(s), plants, graph, mode, dt, duration, the metrics, the closest pair and
                    what the safety filter did (see ``summarise``)
DIR/events.jsonl    one JSON object per event: perturbation, edge-added, edge-removed, ...
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from swarm.core.gains import formation_gains_on
from swarm.core.geometry import rotate_inverse
from swarm.core.graph import true_pairs
from swarm.core.laws import LawConfig
from swarm.core.laws.chapter3 import saturated_input_bounds
from swarm.core.laws.chapter3.lyapunov import heading_lyapunov, kinematic_tracking_lyapunov, saturated_tracking_lyapunov
from swarm.core.metrics import (
    LARGE_N,
    PAIR_BUDGET,
    edge_counts,
    formation_index,
    lyapunov,
    lyapunov_on_edges,
    max_coordination_error,
    phase_settle_times,
    phase_starts,
    rounded,
    tracking_norms,
)
from swarm.core.run import Run
from swarm.scenario import Scenario
from swarm.scenario.chapters import cascade_gains
from swarm.scenario.conditions import Violation, saturation_bounds, stability_limit
from swarm.scenario.plants import chapter4_only, robot_laws, robot_plants
from swarm.scenario.violations import feedforward_extremes

TRAJECTORY_HEADER = ["t", "agent", "x", "y", "theta", "x_d", "y_d", "theta_d", "e_x", "e_y", "theta_e", "v", "omega"]
SCHEMA_VERSION = 1


def lyapunov_series(run: Run, scenario: Scenario) -> tuple[np.ndarray, str]:
    """V at every sample, and which function it is: the Chapter 4 law's (4.15), (4.35), (4.50),
    (4.65); for the Chapter 3 laws the chapter's stage functions summed ((3.15), or Theorem
    3.2.10's, plus 1/2 |Theta^e|^2; the dynamic law's velocity terms left out); for the Chapter 5
    laws and mixed formations (4.15) on the world-frame errors, i.e. (5.17) / 2 without the z_i^2."""
    gains = scenario.formation_gains()
    ch4 = chapter4_only(scenario)
    if not ch4 and robot_laws(scenario)[0].chapter == 3:
        c, c_pair = cascade_gains(scenario)
        err = np.concatenate((rotate_inverse(run.q[..., 2], run.e), run.theta_e[..., None]), axis=-1)
        if scenario.law.name == "cascade-saturated":
            return saturated_tracking_lyapunov(err) + heading_lyapunov(
                err
            ), "Thm 3.2.10: 1/2 |(X, Y)|^2 + 1/2 |Theta|^2"
        return kinematic_tracking_lyapunov(err, c, c_pair) + heading_lyapunov(err), "(3.15) + 1/2 |Theta^e|^2"
    law = scenario.law if ch4 and isinstance(scenario.law, LawConfig) else LawConfig()
    v = np.empty(run.t.size)
    n = run.e.shape[-2]
    if n > LARGE_N:  # on each sample's edges: no (N, N, 2) arrays for a thousand robots
        for k in range(run.t.size):
            i, j = true_pairs(run.adjacency[k])
            v[k] = lyapunov_on_edges(law, run.e[k], run.theta_e[k], gains.c_e, i, j, gains.pair_sigma[i, j])
        n = 0  # nothing left for the dense loop below
    chunk = max(1, PAIR_BUDGET // max(1, n * n))  # (ticks, N, N, 2) gains stay bounded at any N
    for k0 in range(0, run.t.size if n else 0, chunk):
        k1 = min(run.t.size, k0 + chunk)
        pairs = np.stack([formation_gains_on(gains, a).c_sigma for a in run.adjacency[k0:k1]])
        v[k0:k1] = lyapunov(law, run.e[k0:k1], run.theta_e[k0:k1], gains.c_e, pairs)
    if not ch4:
        return v, "(4.15) = (5.17)/2 without the z_i^2 terms"
    return v, {"pure-coordination": "(4.35)", "saturated-pure-coordination": "(4.65)"}.get(
        law.name, "(4.50)" if law.saturated else "(4.15)"
    )


def run_metrics(run: Run, scenario: Scenario) -> dict[str, Any]:
    """Time series of the metrics: I, V (and which function it is), max ||e_i||, max ||sigma_ij||, edge count."""
    l = scenario.reference.shape.evaluate(run.t).l
    v, label = lyapunov_series(run, scenario)
    return {
        "I": formation_index(run.q[..., :2], l),
        "V": v,
        "V_function": label,
        "e_norm": tracking_norms(run.e),
        "sigma_max": max_coordination_error(run.e),
        "edges": edge_counts(run.adjacency),
    }


def proximity_summary(run: Run, scenario: Scenario) -> dict[str, Any]:
    """The closest pair over the run (distance, time, robot ids) and, with [safety], what the filter did."""
    d_min, pair = run.proximity()
    if d_min.size == 0 or not np.isfinite(d_min).any():
        return {"min_pair_distance_m": None, "t_s": None, "pair": None}
    k = int(np.argmin(d_min))
    out: dict[str, Any] = {
        "min_pair_distance_m": rounded(float(d_min[k])),
        "t_s": rounded(float(run.t[k])),
        "pair": [int(i) + 1 for i in pair[k]],
    }
    if scenario.safety is not None:
        d_s = scenario.safety.safety_distance_m
        active, feasible = run.safety_active, run.safety_feasible
        out["safety"] = {
            **scenario.safety.model_dump(),
            "samples_below_d_s": int(np.sum(d_min < d_s)),
            "active_tick_share": None if active is None else rounded(float(np.mean(active.any(axis=1)))),
            "active_robot_tick_share": None if active is None else rounded(float(np.mean(active))),
            "infeasible_robot_ticks": None if feasible is None else int(np.sum(~feasible)),
        }
    return out


def summarise(run: Run, scenario: Scenario, mode: str, violations: list[Violation]) -> dict[str, Any]:
    """summary.json's content. Input maxima come twice: as commanded by the law (run.v, run.omega;
    what Theorem 4.2.8's bounds (4.48), (4.49) speak of) and as applied, i.e. clipped to the
    scenario's actuator limits (3.35) as every plant does (taken from the commanded inputs, so a
    recording that stores only those reports the same)."""
    m = run_metrics(run, scenario)
    v_app, w_app = scenario.limits.actuator_limits().apply(run.v, run.omega)
    t = run.t
    tol = scenario.settle_tolerance_m
    starts = phase_starts(run.events)
    e_max = m["e_norm"].max(axis=1)
    lim = stability_limit(scenario)
    summary: dict[str, Any] = {
        "schema": SCHEMA_VERSION,
        "scenario": scenario.name,
        "law": scenario.law.name,
        "plant": scenario.plant.kind,
        "normaliser": scenario.law.normaliser if scenario.law.saturated else None,
        "graph": scenario.graph.model_dump(),
        "mode": mode,
        "dt_s": scenario.dt_s,
        "duration_s": float(t[-1]),
        "robots": scenario.size,
        "sampled_stability_limit_s": rounded(lim.dt_max_s),
        "violations": [{"condition": v.condition, "message": v.message} for v in violations],
        "metrics": {
            "I_peak": rounded(m["I"].max()),
            "I_final": rounded(m["I"][-1]),
            "V_initial": rounded(m["V"][0]),
            "V_final": rounded(m["V"][-1]),
            "V_function": m["V_function"],
            "final_e_norm_m": [rounded(x) for x in m["e_norm"][-1]],
            "final_sigma_max_m": rounded(m["sigma_max"][-1]),
            "max_abs_v_m_s": rounded(np.abs(run.v).max()),  # commanded by the law
            "max_abs_omega_rad_s": rounded(np.abs(run.omega).max()),
            "max_abs_v_applied_m_s": rounded(np.abs(v_app).max()),  # after the limits (3.35)
            "max_abs_omega_applied_rad_s": rounded(np.abs(w_app).max()),
            "settle_tolerance_m": tol,
            "tracking_settle": phase_settle_times(t, e_max, tol, starts),
            "coordination_settle": phase_settle_times(t, m["sigma_max"], tol, starts),
            "edges_min": int(m["edges"].min()),
            "edges_max": int(m["edges"].max()),
            "edge_changes": sum(1 for ev in run.events if str(ev["kind"]).startswith("edge-") and ev["t"] != t[0]),
        },
        "proximity": proximity_summary(run, scenario),
    }
    laws, plants = robot_laws(scenario), robot_plants(scenario)
    if len(set(laws)) > 1 or len({p.kind for p in plants}) > 1:  # a mixed formation: each robot's
        summary["laws"] = [law.name for law in laws]
        summary["plants"] = [p.kind for p in plants]
    if scenario.law.name == "cascade-saturated":
        summary["saturation"] = cascade_saturation(run, scenario)
    if scenario.law.saturated:
        b = saturation_bounds(scenario)
        lim_a = scenario.limits.actuator_limits()
        pure = not scenario.law.tracks
        summary["saturation"] = {
            "v_bar": rounded(lim_a.v_max_m_s),
            "omega_bar": rounded(lim_a.omega_max_rad_s),
            "v_star": [rounded(x) for x in b.v_star],
            "omega_star": [rounded(x) for x in b.omega_star],
            ("4.63" if pure else "4.48") + "_needed_v_bar": rounded(b.v_needed.max()),
            ("4.64" if pure else "4.49") + "_needed_omega_bar": rounded(b.omega_needed_printed.max()),
            "tight_needed_omega_bar": rounded(b.omega_needed_tight.max()),
            ("4.63" if pure else "4.48") + "_holds": bool(np.all(b.v_needed <= lim_a.v_max_m_s)),
            ("4.64" if pure else "4.49") + "_holds": bool(np.all(b.omega_needed_printed <= lim_a.omega_max_rad_s)),
            "tight_holds": bool(np.all(b.omega_needed_tight <= lim_a.omega_max_rad_s)),
            "max_abs_v_commanded": rounded(np.abs(run.v).max()),
            "max_abs_omega_commanded": rounded(np.abs(run.omega).max()),
            "max_abs_v_applied": rounded(np.abs(v_app).max()),
            "max_abs_omega_applied": rounded(np.abs(w_app).max()),
            # Schema-1 names of the commanded maxima, kept for their readers.
            "max_abs_v_reached": rounded(np.abs(run.v).max()),
            "max_abs_omega_reached": rounded(np.abs(run.omega).max()),
            "v_within_v_bar": bool(np.abs(run.v).max() <= lim_a.v_max_m_s + 1e-12),
            "omega_within_omega_bar": bool(np.abs(run.omega).max() <= lim_a.omega_max_rad_s + 1e-12),
        }
    return summary


def cascade_saturation(run: Run, scenario: Scenario) -> dict[str, Any]:
    """(3.52)/(3.53) of Theorem 3.2.10 for the scenario, and the inputs the run reached."""
    law = scenario.law
    assert law.alpha is not None and law.gamma is not None
    c, c_pair = cascade_gains(scenario)
    v_star, w_star, _ = feedforward_extremes(scenario)
    lim = scenario.limits.actuator_limits()
    b = saturated_input_bounds(c, c_pair, law.alpha, law.gamma, v_star, w_star, lim.v_max_m_s, lim.omega_max_rad_s)
    return {
        "v_bar": rounded(lim.v_max_m_s),
        "omega_bar": rounded(lim.omega_max_rad_s),
        "3.52_v_bound": [rounded(x) for x in b.v_bound],
        "3.53_omega_bound": [rounded(x) for x in b.omega_bound],
        "3.43_holds": bool(np.all(b.v_ok)),
        "3.44_holds": bool(np.all(b.omega_ok)),
        "max_abs_v_commanded": rounded(np.abs(run.v).max()),
        "max_abs_omega_commanded": rounded(np.abs(run.omega).max()),
        "v_within_3_52": bool(np.all(np.abs(run.v) <= b.v_bound + 1e-12)),
        "omega_within_3_53": bool(np.all(np.abs(run.omega) <= b.omega_bound + 1e-12)),
    }


def write_trajectory_csv(run: Run, path: Path, present: np.ndarray | None = None) -> None:
    """One row per robot per sample; with `present` (T, N), only the samples actually recorded."""
    n = run.size
    rows = np.empty((run.t.size * n, len(TRAJECTORY_HEADER)))
    rows[:, 0] = np.repeat(run.t, n)
    rows[:, 1] = np.tile(np.arange(1, n + 1), run.t.size)
    rows[:, 2:5] = run.q.reshape(-1, 3)
    rows[:, 5:7] = run.p_d.reshape(-1, 2)
    rows[:, 7] = run.theta_d.ravel()
    rows[:, 8:10] = run.e.reshape(-1, 2)
    rows[:, 10] = run.theta_e.ravel()
    rows[:, 11] = run.v_applied.ravel()
    rows[:, 12] = run.omega_applied.ravel()
    if present is not None:
        rows = rows[present.ravel()]
    with path.open("w", newline="") as fh:
        fh.write(",".join(TRAJECTORY_HEADER) + "\n")
        # Full precision: runs are compared to 1e-9 m (lockstep against the simulator).
        fmt = ["%.9f", "%d"] + ["%.17g"] * (len(TRAJECTORY_HEADER) - 2)
        np.savetxt(fh, rows, fmt=fmt, delimiter=",")


def atomic_write(path: Path, write: Callable[[Path], object]) -> None:
    """write(tmp) a temporary file beside path, then rename it over path: a reader (or a full disk)
    never sees half a file. The temporary file goes if writing fails."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_results(
    run: Run, scenario: Scenario, summary: dict[str, Any], out_dir: Path, present: np.ndarray | None = None
) -> None:
    """Each file atomically, summary.json last (a summary means the rest is whole)."""

    def events(path: Path) -> None:
        with path.open("w") as fh:
            for ev in run.events:
                fh.write(json.dumps(ev) + "\n")

    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write(out_dir / "trajectory.csv", lambda p: write_trajectory_csv(run, p, present))
    atomic_write(out_dir / "proximity.csv", lambda p: write_proximity_csv(run, p))
    atomic_write(out_dir / "events.jsonl", events)
    atomic_write(out_dir / "scenario.json", lambda p: p.write_text(scenario.model_dump_json(indent=2) + "\n"))
    atomic_write(out_dir / "summary.json", lambda p: p.write_text(json.dumps(summary, indent=2) + "\n"))


def write_proximity_csv(run: Run, path: Path) -> None:
    """proximity.csv, a row per sample: t, the closest pair's distance and its robots (1-based), and
    with the safety filter how many robots it changed the input of and how many it could not keep
    every barrier for (empty without a filter)."""
    d_min, pair = run.proximity()
    active = None if run.safety_active is None else run.safety_active.sum(axis=1)
    infeasible = None if run.safety_feasible is None else (~run.safety_feasible).sum(axis=1)
    with path.open("w") as fh:
        fh.write("t,min_distance_m,agent_a,agent_b,filter_active,filter_infeasible\n")
        for k in range(run.t.size):
            d = f"{d_min[k]:.9g}" if np.isfinite(d_min[k]) else ""
            a, b = (int(pair[k, 0]) + 1, int(pair[k, 1]) + 1) if pair[k, 0] >= 0 else ("", "")
            act = "" if active is None else int(active[k])
            inf = "" if infeasible is None else int(infeasible[k])
            fh.write(f"{run.t[k]:.9f},{d},{a},{b},{act},{inf}\n")


def read_trajectory_csv(path: Path) -> dict[str, np.ndarray]:
    """The columns of a trajectory.csv, as arrays (agent as int)."""
    with path.open() as fh:
        header = next(csv.reader(fh))
    if header != TRAJECTORY_HEADER:
        raise ValueError(f"{path}: header {header} is not the results format's {TRAJECTORY_HEADER}")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    cols = {name: data[:, k] for k, name in enumerate(header)}
    cols["agent"] = cols["agent"].astype(int)
    return cols
