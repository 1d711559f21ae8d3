"""The distributed safety filter (swarm.core.safety): safe commands pass untouched, filtered ones meet
every sensed barrier within the limits and solve the QP, the sampled-time guarantee holds against any
neighbour motion within v_o, and robots thrown across each other keep d_s."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog, minimize

from swarm.core.graph import distances
from swarm.core.plant import EPUCK, ActuatorLimits, unicycle_step
from swarm.core.safety import SafetyConfig, barrier, lookahead_point, safe_inputs

LIMITS = [EPUCK, ActuatorLimits(v_max_m_s=0.5, omega_max_rad_s=3.0)]
DTS = [0.01, 0.02, 0.05, 0.1]


@st.composite
def scenes(draw: st.DrawFn) -> dict:
    """B robots with K neighbour slots each, some masked, some stale, around the robots."""
    b = draw(st.integers(1, 3))
    k = draw(st.integers(0, 5))
    limits = draw(st.sampled_from(LIMITS))
    cfg = SafetyConfig(
        safety_distance_m=draw(st.floats(0.0, 0.3)),
        sensing_radius_m=draw(st.floats(0.2, 1.5)),
        gamma=draw(st.floats(0.05, 1.0)),
        lookahead_m=draw(st.floats(0.01, 0.2)),
        neighbour_speed_m_s=draw(st.one_of(st.none(), st.floats(0.0, 0.3))),
    )
    dt = draw(st.sampled_from(DTS))
    vo = cfg.neighbour_speed(limits)
    coord = st.floats(-1.0, 1.0)
    q = np.array([[draw(coord), draw(coord), draw(st.floats(-math.pi, math.pi))] for _ in range(b)])
    p = lookahead_point(q, cfg.lookahead_m)
    others = np.zeros((b, k, 2))
    age = np.zeros((b, k))
    for i in range(b):
        for j in range(k):
            age[i, j] = draw(st.sampled_from([0.0, 0.0, 0.02, 0.1]))
            if draw(st.booleans()):  # anywhere around
                others[i, j] = q[i, :2] + [draw(coord), draw(coord)]
            else:  # near the barrier's boundary, where the constraint binds: h ~ v_o dt / gamma
                h = draw(st.floats(-0.5, 3.0)) * max(vo, 0.01) * dt / cfg.gamma
                r = max(cfg.barrier_distance_m + vo * age[i, j] + h, 0.0)
                phi = draw(st.floats(-math.pi, math.pi))
                others[i, j] = p[i] + r * np.array([math.cos(phi), math.sin(phi)])
    mask = np.array([[draw(st.floats(0, 1)) < 0.85 for _ in range(k)] for _ in range(b)], dtype=bool).reshape(b, k)
    v = np.array([draw(st.floats(-1, 1)) * limits.v_max_m_s for _ in range(b)])
    w = np.array([draw(st.floats(-1, 1)) * limits.omega_max_rad_s for _ in range(b)])
    return {"q": q, "v": v, "w": w, "others": others, "mask": mask.reshape(b, k), "age": age.reshape(b, k),
            "cfg": cfg, "limits": limits, "dt": dt}  # fmt: skip


def constraints(s: dict, i: int) -> list[tuple[float, float, float]]:
    """Robot i's sensed half-planes (g_1, g_2, b) in u = (v, a omega), written out from the docstring."""
    cfg, lim, dt = s["cfg"], s["limits"], s["dt"]
    x, y, th = s["q"][i]
    a = cfg.lookahead_m
    vo = lim.v_max_m_s if cfg.neighbour_speed_m_s is None else cfg.neighbour_speed_m_s
    eps = 0.5 * lim.omega_max_rad_s * dt**2 * math.sqrt(lim.v_max_m_s**2 + (a * lim.omega_max_rad_s) ** 2)
    px, py = x + a * math.cos(th), y + a * math.sin(th)
    out = []
    for (cx, cy), used, age in zip(s["others"][i], s["mask"][i], s["age"][i], strict=True):
        if not used or math.hypot(x - cx, y - cy) > cfg.sensing_radius_m:
            continue
        r = math.hypot(px - cx, py - cy)
        nx, ny = ((px - cx) / r, (py - cy) / r) if r >= 1e-12 else (-math.cos(th), -math.sin(th))
        h = r - (cfg.safety_distance_m + a) - vo * age
        g1 = nx * math.cos(th) + ny * math.sin(th)
        g2 = -nx * math.sin(th) + ny * math.cos(th)
        out.append((g1, g2, vo + eps / dt - cfg.gamma * h / dt))
    return out


def slacks(s: dict, i: int, v: float, w: float) -> list[float]:
    a = s["cfg"].lookahead_m
    return [g1 * v + g2 * a * w - b for g1, g2, b in constraints(s, i)]


def run(s: dict, v: np.ndarray | None = None, w: np.ndarray | None = None):  # type: ignore[no-untyped-def]
    return safe_inputs(
        s["q"], s["v"] if v is None else v, s["w"] if w is None else w, s["others"], s["mask"],
        s["cfg"], s["limits"], s["dt"], s["age"],
    )  # fmt: skip


@settings(max_examples=400)
@given(scenes())
def test_a_command_that_is_already_safe_is_never_changed(s: dict) -> None:
    out = run(s)
    for i in range(len(s["q"])):
        sensed = len(constraints(s, i))
        event("no neighbour sensed" if not sensed else ("changed" if out.active[i] else "safe, sensed"))
        if all(sl >= 0 for sl in slacks(s, i, s["v"][i], s["w"][i])):
            assert out.v[i] == s["v"][i] and out.omega[i] == s["w"][i]  # bit for bit
            assert not out.active[i] and out.feasible[i]
    # The filter's own (safe) output is safe: filtering it again changes nothing.
    again = run(s, out.v, out.omega)
    ok = out.feasible
    np.testing.assert_array_equal(again.v[ok], out.v[ok])
    np.testing.assert_array_equal(again.omega[ok], out.omega[ok])
    assert not again.active[ok].any()


def test_far_or_masked_neighbours_change_nothing() -> None:
    cfg = SafetyConfig(safety_distance_m=0.1, sensing_radius_m=0.3)
    q = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, math.pi]])
    v, w = np.array([0.13, -0.05]), np.array([1.7, -0.3])
    others = np.array([[[0.31, 0.0], [0.05, 0.0]], [[0.0, 0.0], [1.0, 0.31]]])  # near ones masked
    mask = np.array([[True, False], [True, True]])
    out = safe_inputs(q, v, w, others, mask, cfg, EPUCK, 0.02)
    np.testing.assert_array_equal(out.v, v)
    np.testing.assert_array_equal(out.omega, w)
    assert not out.active.any() and out.feasible.all() and np.isinf(out.h_min).all()


@settings(max_examples=300)
@given(scenes())
def test_filtered_command_meets_every_sensed_barrier_within_the_limits_and_solves_the_qp(s: dict) -> None:
    out = run(s)
    lim, a = s["limits"], s["cfg"].lookahead_m
    assert np.all(np.abs(out.v) <= lim.v_max_m_s) and np.all(np.abs(out.omega) <= lim.omega_max_rad_s)
    for i in range(len(s["q"])):
        cons = constraints(s, i)
        sl = slacks(s, i, out.v[i], out.omega[i])
        # Independent feasibility check (an LP over the box): the flag tells the truth.
        box = [(-lim.v_max_m_s, lim.v_max_m_s), (-a * lim.omega_max_rad_s, a * lim.omega_max_rad_s)]
        if cons:
            lp = linprog([0, 0], A_ub=[[-g1, -g2] for g1, g2, _ in cons], b_ub=[-b for *_, b in cons], bounds=box)
            lp_feasible = lp.status == 0
        else:
            lp_feasible = True
        event(f"feasible={bool(out.feasible[i])} active={bool(out.active[i])} constraints>1={len(cons) > 1}")
        if out.feasible[i]:
            assert all(x >= -1e-9 for x in sl), sl
            assert lp_feasible
        else:
            assert not lp_feasible or min(sl) > -1e-7  # at most a tolerance away from the boundary
            continue
        if not cons:
            continue
        # Optimality against an independent solver: no feasible command is closer to u0.
        u0 = np.array([s["v"][i], a * s["w"][i]])
        cost = (out.v[i] - u0[0]) ** 2 + (a * out.omega[i] - u0[1]) ** 2
        ref = minimize(
            lambda u, u0=u0: float(np.sum((u - u0) ** 2)), np.clip(u0, *np.array(box).T), method="SLSQP", bounds=box,
            constraints=[{"type": "ineq", "fun": lambda u, c=c: c[0] * u[0] + c[1] * u[1] - c[2]} for c in cons],
            options={"ftol": 1e-14, "maxiter": 500},
        )  # fmt: skip
        if ref.success and all(c[0] * ref.x[0] + c[1] * ref.x[1] - c[2] >= -1e-9 for c in cons):
            assert cost <= ref.fun + 1e-8


def test_barrier_matches_the_written_out_formulas() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        b, k = 3, 4
        s = {
            "q": np.c_[rng.uniform(-1, 1, (b, 2)), rng.uniform(-math.pi, math.pi, b)],
            "others": rng.uniform(-1, 1, (b, k, 2)),
            "mask": rng.random((b, k)) < 0.7,
            "age": rng.choice([0.0, 0.05], (b, k)),
            "cfg": SafetyConfig(0.1, 0.8, gamma=0.3, lookahead_m=0.07, neighbour_speed_m_s=0.2),
            "limits": EPUCK,
            "dt": 0.02,
        }
        bar = barrier(s["q"], s["others"], s["mask"], s["cfg"], s["limits"], s["dt"], s["age"])
        for i in range(b):
            mine = np.array(constraints(s, i)).reshape(-1, 3)
            sensed = bar.sensed[i]
            np.testing.assert_allclose(bar.g[i][sensed], mine[:, :2], atol=1e-12)
            np.testing.assert_allclose(bar.b[i][sensed], mine[:, 2], atol=1e-10)
            np.testing.assert_allclose(np.linalg.norm(bar.g[i][sensed], axis=-1), 1.0, atol=1e-12)


@settings(max_examples=300)
@given(scenes(), st.data())
def test_one_period_keeps_the_look_ahead_point_clear_of_any_neighbour_motion(s: dict, data: st.DataObject) -> None:
    """The sampled-time argument: from h_k >= 0 and a feasible filter, the true distance from p_i to the
    neighbour's true axle centre stays >= D + h_k (1 - gamma s/dt) over the held period, whatever the
    neighbour does within v_o (started anywhere within v_o tau of its published position)."""
    cfg, lim, dt = s["cfg"], s["limits"], s["dt"]
    bar = barrier(s["q"], s["others"], s["mask"], cfg, lim, dt, s["age"])
    out = run(s)
    vo = cfg.neighbour_speed(lim)
    big_d = cfg.barrier_distance_m
    for i in range(len(s["q"])):
        if not out.feasible[i]:
            continue
        for j in np.flatnonzero(bar.sensed[i] & (bar.h[i] >= 0)):
            event(f"pair checked, filter active={bool(out.active[i])}")
            if data.draw(st.booleans()):  # anything within v_o
                drift = data.draw(st.floats(0, 1)) * vo * s["age"][i, j]
                phi = data.draw(st.floats(-math.pi, math.pi))
                qj = np.array([*(s["others"][i, j] + drift * np.array([math.cos(phi), math.sin(phi)])), phi])
                vj, wj = data.draw(st.floats(-1, 1)) * vo, data.draw(st.floats(-5, 5))
            else:  # the worst case: from v_o tau closer, straight at p_i at full speed
                n = lookahead_point(s["q"][i], cfg.lookahead_m) - s["others"][i, j]
                n = n / max(float(np.linalg.norm(n)), 1e-12)
                qj = np.array([*(s["others"][i, j] + vo * s["age"][i, j] * n), math.atan2(n[1], n[0])])
                vj, wj = vo, 0.0
            for frac in (0.25, 0.5, 0.75, 1.0):
                qi = unicycle_step(s["q"][i], out.v[i], out.omega[i], frac * dt)
                cj = unicycle_step(qj, vj, wj, frac * dt)[:2]
                d = np.linalg.norm(lookahead_point(qi, cfg.lookahead_m) - cj)
                assert d >= big_d + bar.h[i, j] * (1 - cfg.gamma * frac) - 1e-9
                # ... so the axle centres keep d_s.
                assert np.linalg.norm(qi[:2] - cj) >= cfg.safety_distance_m - 1e-9


def test_config_checks_and_derived_figures() -> None:
    cfg = SafetyConfig(safety_distance_m=0.1, sensing_radius_m=0.5, gamma=0.5, lookahead_m=0.05)
    assert cfg.barrier_distance_m == pytest.approx(0.15)
    assert cfg.neighbour_speed(EPUCK) == EPUCK.v_max_m_s
    assert cfg.sampling_margin_m(EPUCK, 0.02) == pytest.approx(0.5 * 1.7 * 0.02**2 * math.hypot(0.13, 0.085))
    assert cfg.min_sensing_radius_m(EPUCK, 0.02, 0.1) == pytest.approx(0.1 + 0.1 + 0.26 * 0.02 + 0.013)
    for bad in ({"gamma": 0.0}, {"gamma": 1.5}, {"lookahead_m": 0.0}, {"sensing_radius_m": 0.0}):
        with pytest.raises(ValueError):
            SafetyConfig(**{"safety_distance_m": 0.1, "sensing_radius_m": 0.5, **bad})
    with pytest.raises(ValueError, match="finite actuator limits"):
        safe_inputs(np.zeros((1, 3)), [0.0], [0.0], np.zeros((1, 0, 2)), np.zeros((1, 0), bool), cfg,
                    ActuatorLimits(), 0.02)  # fmt: skip


# --- closed loop: robots thrown across each other ------------------------------------------------------


def swap(n: int, filtered: bool, delay_ticks: int = 0, seed: int = 0) -> dict:
    """n robots on a 0.6 m circle drive to the antipodal points, all through the centre at once.

    A go-to-goal law on the look-ahead point, the E-Puck limits, 50 Hz, the exact plant; with the filter,
    every robot sees every other robot's position published delay_ticks ago (with its true age).
    Distances are measured at 5 points within each held period, not only at the ticks.
    """
    cfg = SafetyConfig(safety_distance_m=0.1, sensing_radius_m=0.5, gamma=0.1, lookahead_m=0.05)
    limits, dt, sub, steps = EPUCK, 0.02, 5, 800
    assert cfg.sensing_radius_m >= cfg.min_sensing_radius_m(limits, dt, delay_ticks * dt)
    ang = 2 * np.pi * np.arange(n) / n
    q = np.stack((0.6 * np.cos(ang), 0.6 * np.sin(ang), ang + np.pi), axis=-1)
    goal = -q[:, :2].copy()
    q[:, :2] += 0.01 * np.random.default_rng(seed).standard_normal((n, 2))  # not exactly symmetric
    off = ~np.eye(n, dtype=bool)
    published = [q[:, :2].copy()] * (delay_ticks + 1)
    d_min, lookahead_min, active, infeasible = math.inf, math.inf, 0, 0
    for _ in range(steps):
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        u = goal - lookahead_point(q, cfg.lookahead_m)
        v, w = limits.apply(c * u[:, 0] + s * u[:, 1], (-s * u[:, 0] + c * u[:, 1]) / cfg.lookahead_m)
        if filtered:
            seen = np.broadcast_to(published[-1 - delay_ticks], (n, n, 2))
            out = safe_inputs(q, v, w, seen, off, cfg, limits, dt, np.full((n, n), delay_ticks * dt))
            v, w = out.v, out.omega
            active += int(out.active.sum())
            infeasible += int((~out.feasible).sum())
        for _ in range(sub):
            q = unicycle_step(q, v, w, dt / sub)
            d_min = min(d_min, float(distances(q[:, :2])[off].min()))
            pc = np.linalg.norm(lookahead_point(q, cfg.lookahead_m)[:, None, :] - q[None, :, :2], axis=-1)
            lookahead_min = min(lookahead_min, float(pc[off].min()))
        published.append(q[:, :2].copy())
    arrived = int(np.sum(np.linalg.norm(lookahead_point(q, cfg.lookahead_m) - goal, axis=1) < 0.02))
    return {"d_min": d_min, "lookahead_min": lookahead_min, "active": active, "infeasible": infeasible,
            "arrived": arrived, "cfg": cfg, "ticks": steps * n}  # fmt: skip


@pytest.mark.parametrize(
    ("n", "delay_ticks", "always_feasible"),
    [(2, 0, True), (6, 0, True), (6, 3, True), (8, 0, False)],  # 8: crowded, the filter is infeasible at times
)
def test_robots_thrown_across_each_other_keep_the_safety_distance(
    n: int, delay_ticks: int, always_feasible: bool
) -> None:
    bare = swap(n, filtered=False)
    safe = swap(n, filtered=True, delay_ticks=delay_ticks)
    cfg = safe["cfg"]
    print(
        f"\nswap n={n} delay={delay_ticks} ticks: min pair distance without filter {bare['d_min']:.4f} m "
        f"(arrived {bare['arrived']}/{n}); with filter {safe['d_min']:.4f} m, "
        f"|p_i - c_j| >= {safe['lookahead_min']:.4f} m (d_s {cfg.safety_distance_m}, D {cfg.barrier_distance_m:.2f}); "
        "filter active "
        f"{safe['active']}/{safe['ticks']} robot-ticks, infeasible {safe['infeasible']}, arrived {safe['arrived']}/{n}"
    )
    assert bare["d_min"] < cfg.safety_distance_m
    if always_feasible:
        assert safe["infeasible"] == 0  # so the guarantee's premise held throughout
    assert safe["lookahead_min"] >= cfg.barrier_distance_m - 1e-9
    assert safe["d_min"] >= cfg.safety_distance_m


def test_proximity_csv_records_the_closest_pair_and_the_filter_per_sample(tmp_path: Path) -> None:
    """The results carry, per sample, the closest pair and what the filter did (summary.json the extremes)."""
    import csv
    import json

    from swarm.cli import main

    out = tmp_path / "crossing"
    assert main(["simulate", "thesis-6.4-crossing", "--duration", "4", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "proximity.csv").open()))
    assert len(rows) == 4001
    d = [float(r["min_distance_m"]) for r in rows]
    summary = json.loads((out / "summary.json").read_text())["proximity"]
    k = int(np.argmin(d))
    assert d[k] == pytest.approx(summary["min_pair_distance_m"], rel=1e-5)
    assert [int(rows[k]["agent_a"]), int(rows[k]["agent_b"])] == summary["pair"]
    active = [int(r["filter_active"]) for r in rows]
    assert sum(a > 0 for a in active) / len(active) == pytest.approx(summary["safety"]["active_tick_share"], abs=1e-5)
    assert max(active[:2000]) == 0 < max(active[2000:])  # after the throw at 2 s it acts (from 3.53 s)
