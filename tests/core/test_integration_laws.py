"""The Chapter 3 and Chapter 5 laws, mixed formations and the safety filter wired into scenarios and
both simulators (issue 12): each law runs from a shipped scenario in both modes and the modes agree
as dt shrinks; feedforward is exact through the scenario path; the runtime's B = 1 calls (the
two-exchange protocol of swarm.core.step) reproduce the simulator bit for bit; the mixed formation
converges and its W does not increase; the safety filter keeps d_s where the bare formation does not."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from swarm.core.general import GeneralCore
from swarm.core.run import Run
from swarm.core.step import Neighbours
from swarm.exceptions import ConditionError, ScenarioError
from swarm.results import summarise
from swarm.scenario import Scenario, load_scenario, parse_scenario
from swarm.scenario.conditions import check, enforce
from swarm.scenario.plants import CarLikePlant, DynamicUnicyclePlant, robot_plants
from swarm.sim import simulate_continuous, simulate_discrete
from swarm.sim.boundary import neighbours_at

from .helpers import coarser_reference, once_per_run, shipped_run

NEW_LAWS = {
    "thesis-6.2": "cascade-kinematic",
    "thesis-6.2-saturated": "cascade-saturated",
    "thesis-6.2-dynamic": "cascade-dynamic",
    "thesis-6.2-carlike": "carlike-backstepping",
}


def max_e(run: Run) -> np.ndarray:
    """max_i ||e_i|| at every sample."""
    return np.max(np.linalg.norm(run.e, axis=-1), axis=1)


def gentle(s: Scenario, offset_m: float = 0.03, **changes: object) -> Scenario:
    """s with every robot started `offset_m` off its desired point (heading, phi or v, omega on their
    desired values): the laws' smooth regime, where the continuous integration is quick."""
    core = s.core()
    d = core.desired(np.array([0.0]))
    rows = []
    for i, (r, plant) in enumerate(zip(s.robots, robot_plants(s), strict=True)):
        x, y = d.p[0, i] + offset_m * np.array([math.cos(1.0 + i), math.sin(1.0 + i)])
        extra: list[float] = []
        if isinstance(plant, CarLikePlant):  # on the desired steering angle atan(l kappa^d)
            extra = [math.atan(plant.wheelbase_m * d.omega[0, i] / d.v[0, i])]
        elif isinstance(plant, DynamicUnicyclePlant):
            extra = [float(d.v[0, i]), float(d.omega[0, i])]
        rows.append({**r.model_dump(), "initial": [float(x), float(y), float(d.theta[0, i]), *extra]})
    return s.replace(robots=rows, **changes)


def run_of(name: str) -> Run:
    """The shipped scenario's discrete run (its conditions hold)."""
    enforce(load_scenario(name))
    return shipped_run(name)


# --- every new law from a scenario, in both simulators -------------------------------------------------


@pytest.mark.parametrize("name", sorted(NEW_LAWS))
def test_each_new_law_runs_from_its_scenario_in_both_simulators(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    coarser_reference(monkeypatch)  # the gap is of first order in dt: 1e-5 m and up
    s = load_scenario(name)
    assert s.law.name == NEW_LAWS[name] and enforce(s) == []
    short = gentle(s, duration_s=2.0, perturbations=[])
    discrete, continuous = simulate_discrete(short), simulate_continuous(short)
    for run in (discrete, continuous):
        assert np.all(np.isfinite(run.q)) and run.q.shape == (round(2.0 / s.dt_s) + 1, 3, 3)
        assert max_e(run)[-1] < max_e(run)[0]  # the errors shrink from the start
    gap = np.max(np.linalg.norm(discrete.q[..., :2] - continuous.q[..., :2], axis=-1))
    print(f"\n{name}: discrete vs continuous over 2 s at dt = {s.dt_s * 1e3:g} ms: {gap:.2e} m")
    assert gap < 2e-3
    # The whole shipped run (discrete) does what its law is for.
    whole = run_of(name)
    final, after = max_e(whole)[-1], max_e(whole)[int(31.0 / s.dt_s)]
    print(f"  60 s: max ||e|| {max_e(whole)[0]:.3f} -> {final:.2e} m (1 s after the perturbation: {after:.3f} m)")
    if name == "thesis-6.2-saturated":  # Section 6.2: (3.38) converges slowly, "not yet seen" in 60 s
        assert final < 0.5
        assert summarise(whole, s, "discrete", [])["saturation"]["v_within_3_52"]
    else:
        assert final < 5e-3 and final < 0.1 * after
    if whole.plant_state is not None and name.endswith("carlike"):  # the steering never meets its stop
        assert np.abs(whole.plant_state[..., 0]).max() < 1.49


@pytest.mark.parametrize(
    ("name", "dt0", "duration_s"),
    [("thesis-6.2", 0.04, 4.0), ("thesis-6.2-dynamic", 0.02, 4.0), ("thesis-6.2-carlike", 0.02, 1.5)],
)
def test_discrete_approaches_continuous_as_dt_shrinks(
    name: str, dt0: float, duration_s: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The zero-order-hold loop converges to the continuous one at first order in dt (every dt a
    divisor of the coarsest; continuous sampled on the coarsest grid)."""
    coarser_reference(monkeypatch)
    s = gentle(load_scenario(name), 0.05, duration_s=duration_s, perturbations=[])
    reference = simulate_continuous(s.replace(dt_s=dt0))
    gaps = []
    for k in (1, 2, 4):
        run = simulate_discrete(s.replace(dt_s=dt0 / k))
        q = run.q[::k][: reference.t.size]
        gaps.append(float(np.max(np.linalg.norm(q[..., :2] - reference.q[..., :2], axis=-1))))
    print(f"\n{name}: max position gap at dt = {dt0 * 1e3:g}, {dt0 * 500:g}, {dt0 * 250:g} ms: {gaps}")
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[0] / gaps[2] > 3.0  # ~4 for first order


@pytest.mark.parametrize("name", ["thesis-6.2", "thesis-6.2-dynamic", "thesis-6.2-carlike"])
def test_feedforward_is_exact_through_the_scenario_path(name: str) -> None:
    """Started on their desired states with every gain zero, the robots stay on them in the continuous
    simulator: the desired states, the feedforward (3.4) / (5.4), the reference accelerations (3.28)
    and the plants are wired consistently (a wrong term would drift at its own size)."""
    s = gentle(load_scenario(name), 0.0, duration_s=10.0, perturbations=[])
    zero = {"c_e": [0.0, 0.0], "c_theta": 0.0, "c_sigma": [0.0, 0.0], "c_theta_pair": 0.0}
    extra = {"c_z": 0.0} if s.gains.c_z is not None else {}
    if s.gains.c_vx is not None:
        extra = {"c_vx": 0.0, "c_vv": 0.0, "c_omega": 0.0}
    run = simulate_continuous(s.replace(gains={**zero, **extra}, dt_s=0.1))
    print(
        f"\n{name}: feedforward alone over 10 s: max ||e|| {max_e(run).max():.2e} m, "
        f"max |theta^e| {np.abs(run.theta_e).max():.2e} rad"
    )
    assert max_e(run).max() < 1e-8 and np.abs(run.theta_e).max() < 1e-7


# --- the runtime's calls (B = 1, neighbours from lists, two exchanges) ----------------------------------


def lockstep_by_lists(s: Scenario, ticks: int) -> np.ndarray:
    """What a distributed lockstep run does, per robot (B = 1) with the plants of Scenario.plants,
    neighbours built from published floats (Neighbours.from_lists, with_e_rate): poses (ticks, N, 3)."""
    n = s.size
    cores = [s.core([i]) for i in range(n)]
    plants = [s.plants([i]) for i in range(n)]
    adj = s.formation_gains().adjacency
    assert adj is not None
    grid = np.arange(ticks) * s.dt_s
    desired = [c.desired(grid) for c in cores]
    out = np.zeros((ticks, n, 3))
    for k in range(ticks):
        obs = [c.observe(k * s.dt_s, p.state, d, k) for c, p, d in zip(cores, plants, desired, strict=True)]
        out[k] = [o.q[0] for o in obs]
        pub = [(float(o.e[0, 0]), float(o.e[0, 1]), float(o.theta_e[0]), float(o.q[0, 2])) for o in obs]
        rates = [tuple(map(float, o.error_rate[0])) if o.error_rate is not None else None for o in obs]
        nbrs = []
        for i in range(n):
            js = [int(j) for j in np.flatnonzero(adj[i])]
            theta = [[pub[j][3] for j in js]]
            er = [[rates[j] for j in js]] if rates[0] is not None else None
            nbrs.append(Neighbours.from_lists([[(j, *pub[j][:3]) for j in js]], theta=theta, error_rate=er))
        if cores[0].exchanges == 2:  # the second exchange: every robot's e_j' of this tick
            half = [c.act_speed(o, nb) for c, o, nb in zip(cores, obs, nbrs, strict=True)]
            e_rate = [tuple(map(float, h.e_rate[0])) for h in half]
            nbrs = [nb.with_e_rate([[e_rate[int(j)] for j in nb.index[0]]]) for nb in nbrs]
        for c, o, nb, p in zip(cores, obs, nbrs, plants, strict=True):
            cmd = c.act(o, nb, s.dt_s)
            p.command(*cmd.plant_inputs(), s.dt_s)
    return out


@pytest.mark.parametrize("name", ["mixed-formation", "thesis-6.2-dynamic", "thesis-6.2"])
def test_b1_agents_with_published_floats_reproduce_the_simulator_bit_for_bit(name: str) -> None:
    s = load_scenario(name).replace(duration_s=1.0, perturbations=[])
    ticks = s.steps + 1
    agents = lockstep_by_lists(s, ticks)
    sim = simulate_discrete(s)
    assert np.max(np.abs(agents - sim.q)) == 0.0
    assert isinstance(s.core(), GeneralCore) and s.core().exchanges == (2 if name == "mixed-formation" else 1)


def test_the_steering_law_refuses_to_run_without_the_second_exchange() -> None:
    s = load_scenario("thesis-6.2-carlike")
    core = s.core()
    obs = core.observe(0.0, s.initial_full_states)
    nbrs = core.all_visible(obs, s.formation_gains().adjacency)
    with pytest.raises(ValueError, match="act_speed first"):
        core.act(obs, nbrs, s.dt_s)
    with pytest.raises(ValueError, match=r"full states \(B, 4\)"):
        core.observe(0.0, s.initial_states)
    assert core.act(obs, neighbours_at(core, obs, s.formation_gains().adjacency), s.dt_s).q_next.shape == (3, 4)


# --- the mixed formation -------------------------------------------------------------------------------


def test_mixed_formation_converges() -> None:
    s = load_scenario("mixed-formation")
    assert enforce(s) == [] and [r.plant.kind if r.plant else "unicycle" for r in s.robots] == [
        "unicycle",
        "carlike",
        "unicycle",
        "carlike",
    ]
    run = run_of("mixed-formation")
    e = max_e(run)
    peak = e[run.t > 20.0].max()
    print(f"\nmixed-formation: max ||e|| {e[0]:.3f} m -> {e[-1]:.2e} m at 60 s; after the perturbation {peak:.3f} m")
    assert e[-1] < 5e-3 and e[-1] < 0.05 * peak
    assert np.all(np.abs(run.plant_state[..., 0][:, [1, 3]]) < 0.5)  # car-likes' steering stays moderate


def test_mixed_formation_w_does_not_increase_in_continuous_time() -> None:
    """docs/theory.md §8: W = sum_i [(theta_i^e)^2 + e_i^T C^e e_i + 1/2 sum_j c_ij |sigma_ij|^2]
    + sum_{car-likes} z_i^2 (= 2 V(4.15) + sum z^2) is non-increasing along the continuous closed loop."""
    s = load_scenario("mixed-formation").replace(duration_s=6.0, dt_s=0.01, perturbations=[])
    run = simulate_continuous(s)
    core = s.core()
    g = s.formation_gains()
    c = g.pair_sigma[..., 0] * g.adjacency
    w = []
    for k in range(run.t.size):
        state = np.concatenate((run.q[k], run.plant_state[k]), axis=1)
        obs = core.observe(float(run.t[k]), state)
        assert isinstance(core, GeneralCore)
        z = core.backstepping_errors(obs, core.all_visible(obs, g.adjacency))
        sigma2 = np.sum((obs.e[:, None, :] - obs.e[None, :, :]) ** 2, axis=-1)
        w.append(
            np.sum(obs.theta_e**2 + np.sum(g.c_e * obs.e**2, axis=-1)) + 0.5 * np.sum(c * sigma2) + np.nansum(z**2)
        )
    w = np.array(w)
    print(f"\nmixed-formation: W {w[0]:.4g} -> {w[-1]:.4g} over 6 s; largest increase {np.diff(w).max():.2e}")
    assert np.all(np.diff(w) <= 1e-9 * w[:-1]) and w[-1] < 0.2 * w[0]


# --- the safety filter ---------------------------------------------------------------------------------


@functools.cache
def crossing(filtered: bool) -> tuple[Scenario, Run]:
    """thesis-6.4-crossing's first 30 s of 40 (dt 1 ms, the filter's QP at every tick): the bare
    formation's closest approach is at 9.5 s; at 30 s max ||e|| is 1.5 cm with the filter (0.70 m
    after the throw) and 6.5 mm without, both well inside the bounds asserted below."""
    s = load_scenario("thesis-6.4-crossing").replace(duration_s=30.0)
    if not filtered:
        s = s.replace(safety=None)
    enforce(s)
    if filtered:  # (one test)
        return s, simulate_discrete(s)
    return s, once_per_run("crossing-bare", lambda: simulate_discrete(s))  # (two tests)


def test_without_the_filter_the_crossing_robots_come_closer_than_d_s() -> None:
    s, run = crossing(False)
    d_s = load_scenario("thesis-6.4-crossing").safety.safety_distance_m  # type: ignore[union-attr]
    d, pair = run.proximity()
    k = int(np.argmin(d))
    print(
        f"\nthesis-6.4-crossing without the filter: min pair distance {d[k]:.4f} m at t = {run.t[k]:.2f} s "
        f"(robots {pair[k] + 1}), {int(np.sum(d < d_s))} samples below d_s = {d_s} m"
    )
    assert d[k] < d_s


def test_with_the_filter_every_pair_keeps_d_s_and_the_formation_converges() -> None:
    s, run = crossing(True)
    assert s.safety is not None
    d_s = s.safety.safety_distance_m
    summary = summarise(run, s, "discrete", enforce(s))
    prox = summary["proximity"]
    print(f"\nthesis-6.4-crossing with the filter: {prox}")
    assert prox["min_pair_distance_m"] >= d_s and prox["safety"]["samples_below_d_s"] == 0
    assert 0 < prox["safety"]["active_tick_share"] < 1
    e = max_e(run)
    t_p = s.perturbations[0].t_s
    peak = e[run.t > t_p].max()
    print(f"  max ||e||: {peak:.3f} m after the throw -> {e[-1]:.2e} m at {run.t[-1]:g} s")
    assert e[-1] < 0.05 * peak and e[-1] < 0.03
    _, bare = crossing(False)
    assert max_e(bare)[-1] < 0.03  # the bare formation converges too (it only collides on the way)


def test_the_filter_has_no_continuous_variant_and_says_so() -> None:
    with pytest.raises(ScenarioError, match="no continuous variant"):
        simulate_continuous(load_scenario("thesis-6.4-crossing").replace(duration_s=0.01))


# --- scenarios and conditions at the edge --------------------------------------------------------------


BASE = load_scenario("thesis-6.2").model_dump_json()


def variant(**changes: object) -> Scenario:
    return Scenario.model_validate({**Scenario.model_validate_json(BASE).model_dump(), **changes})


CAR = {"name": "carlike-backstepping", "chi": {"bound": 0.02}}
DYN = {"name": "cascade-dynamic"}
BODY = {"mass_kg": 1.0, "inertia_kg_m2": 1.0}
BAD = [
    ({"law": CAR}, r"robot 1 runs law 'carlike-backstepping'.*plant is 'unicycle'"),
    ({"law": {"name": "carlike-backstepping"}}, "needs the saturation function chi"),
    ({"law": {"name": "cascade-saturated", "alpha": {"bound": 0.05}}}, "needs the saturation function gamma"),
    ({"law": {"name": "cascade-kinematic", "chi": {"bound": 0.05}}}, "does not use chi"),
    ({"law": {**CAR, "chi": {"kind": "clip", "bound": 0.02}}}, "continuously differentiable"),
    ({"law": CAR, "plant": {"wheelbase_m": 0.1}}, "need gains.c_z"),
    ({"law": DYN, "plant": {**BODY, "mass_kg": 0.0}}, "greater than 0"),
    (
        {
            "law": DYN,
            "plant": BODY,
            "gains": {"c_e": [1, 30], "c_vx": 1, "c_vv": 1, "c_omega": 1},
            "limits": {"preset": "epuck"},
        },
        r"remove \[limits\]",
    ),
    ({"gains": {"c_e": [1, 30], "c_z": 3.0}}, "gains.c_z is used only by the car-like laws"),
    ({"safety": {"safety_distance_m": 0.05, "sensing_radius_m": 0.3}}, "needs finite actuator limits"),
    (
        {
            "robots": [
                {"id": 1, "initial": [0, 0, 0, 0]},
                {"id": 2, "initial": [1, 0, 0]},
                {"id": 3, "initial": [2, 0, 0]},
            ]
        },
        r"robot 1: initial has 4 values; a unicycle takes \(x, y, theta\)",
    ),
]


@pytest.mark.parametrize(("changes", "message"), BAD)
def test_bad_configurations_are_refused_with_readable_errors(changes: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        variant(**changes)


def test_car_likes_take_one_gain_each_and_mixed_chapter_3_is_refused() -> None:
    car = load_scenario("thesis-6.2-carlike").model_dump()
    with pytest.raises(ValueError, match=r"robot 1 \(car-like law\) takes one tracking gain"):
        Scenario.model_validate({**car, "gains": {**car["gains"], "c_e": [30.0, 20.0]}})
    with pytest.raises(ValueError, match="one coupling gain c_ij per edge"):
        Scenario.model_validate({**car, "gains": {**car["gains"], "c_sigma": [30.0, 20.0]}})
    mixed = load_scenario("thesis-6.2").model_dump()
    mixed["robots"][0]["law"] = {"name": "cascade-saturated", "alpha": {"bound": 0.05}, "gamma": {"bound": 0.1}}
    with pytest.raises(ValueError, match="Chapter 3 laws couple robot-frame errors"):
        Scenario.model_validate(mixed)


def test_chapter_conditions_are_violations_that_allow_waives() -> None:
    # Section 6.2's printed chi (sup 1 m/s) breaks sup |chi| < min v^d: refused, with the numbers.
    car = load_scenario("thesis-6.2-carlike")
    printed = car.replace(law={"name": "carlike-backstepping", "chi": {"kind": "atan", "bound": 1.0}})
    with pytest.raises(ConditionError, match=r"\[carlike-chi\] sup\|chi\| = 1 m/s is not below min v_i\^d = 0.02"):
        enforce(printed)
    assert [v.condition for v in enforce(printed, ("carlike-chi",))] == ["carlike-chi"]
    # (3.38) under the E-Puck's limits breaks (3.43): v* + alpha_bar (c^x + 2 sum c~^x) > v_bar.
    sat = load_scenario("thesis-6.2-saturated").replace(limits={"preset": "epuck"})
    ids = {v.condition for v in check(sat)}
    assert "3.43" in ids and "4.48" not in ids and "tight-4.49" not in ids  # Chapter 4's are skipped
    # A straight line gives no persistent excitation (Theorem 3.2.1 needs it).
    line = load_scenario("thesis-6.2").replace(
        reference={
            **load_scenario("thesis-6.2").reference.model_dump(),
            "trajectory": {"kind": "line", "start": [0, 0], "velocity_m_s": [0.05, 0.0]},
        }
    )
    assert "persistent-excitation" in {v.condition for v in check(line)}
    # Chapter 5 in a mixed formation with a saturated Chapter 4 law lies outside the argument of §8.
    mixed = load_scenario("mixed-formation")
    out = mixed.replace(law={"name": "saturated", "alpha": {"bound": 0.1}, "beta": {"bound": 0.5}})
    assert "mixed-formation" in {v.condition for v in check(out)}


def test_shipped_scenario_files_parse_with_their_plants() -> None:
    text = (
        'name = "x"\nduration_s = 1.0\ndt_s = 0.01\n[law]\nname = "carlike-pure-coordination"\n'
        'chi = { kind = "tanh", bound = 0.05 }\n[plant]\nkind = "carlike"\nwheelbase_m = 0.2\nphi_max_rad = 0.6\n'
        '[reference.trajectory]\nkind = "circle"\ncentre = [0, 0]\nradius_m = 2.0\nrate_rad_s = 0.1\n'
        '[reference.shape]\nkind = "constant"\noffsets_m = [[0, 0.2], [0, -0.2]]\n'
        "[[robots]]\nid = 1\ninitial = [2.0, 0.2, 1.6, 0.1]\n[[robots]]\nid = 2\ninitial = [2.0, -0.2, 1.6]\n"
        '[gains]\nc_theta = 1.0\nc_sigma = [2.0, 2.0]\nc_z = 4.0\n[graph]\nkind = "chain"\n'
    )
    s = parse_scenario(text)
    assert s.initial_full_states.tolist() == [[2.0, 0.2, 1.6, 0.1], [2.0, -0.2, 1.6, 0.0]]
    assert s.formation_gains().c_e.tolist() == [[0.0, 0.0], [0.0, 0.0]]  # pure coordination
    run = simulate_discrete(s)
    assert np.all(np.isfinite(run.q)) and np.max(np.abs(run.plant_state)) <= 0.6
