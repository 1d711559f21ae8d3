"""The built-in laws and plants through the registry compute what the thesis's functions compute,
bit for bit: the one path of law objects (swarm/core/laws/builtin.py) and plant models
(swarm/core/plant_models.py) changes no number. (The shipped scenarios' trajectories, discrete and
continuous, were compared array for array against the code before the registry; tests/core keeps
them against their expectations.)"""

from __future__ import annotations

import numpy as np
import pytest

import swarm
from swarm.core.carlike import DEFAULT_TOL_M, carlike_step
from swarm.core.feedforward import robot_frame
from swarm.core.general import GeneralCore
from swarm.core.laws import LocalInputs, tracking_coordination
from swarm.core.laws.chapter3 import CascadeGains, CascadeInputs, kinematic_cascade
from swarm.core.plant import unicycle_step
from swarm.core.plants import step as plant_step
from swarm.core.step import FormationCore
from swarm.scenario.plants import bound_laws, extra_gains, plant_rows


def graph(s: swarm.Scenario) -> np.ndarray:
    adjacency = s.formation_gains().adjacency
    assert adjacency is not None  # these scenarios' graphs are fixed
    return adjacency


def tick(s: swarm.Scenario, core: FormationCore) -> tuple[object, object]:
    obs = core.observe(0.3, s.initial_full_states)
    nbrs = core.all_visible(obs, graph(s))
    if core.exchanges == 2:
        nbrs = nbrs.with_e_rate_of(core.act_speed(obs, nbrs).e_rate)
    return obs, core.act(obs, nbrs, s.dt_s)


def test_a_chapter_4_law_through_the_registry_is_the_thesis_function() -> None:
    s = swarm.load_scenario("thesis-4.3.1")
    core = s.core()
    obs = core.observe(1.0, s.initial_states)
    nbrs = core.all_visible(obs, graph(s))
    v, omega, _, _ = core.inputs(obs, nbrs)
    x = LocalInputs(obs.q[:, 2], obs.e, obs.theta_e, obs.v_d, obs.omega_d, nbrs.e, nbrs.theta_e)
    v0, w0 = tracking_coordination(x, core.gains_for(nbrs))
    assert np.array_equal(v, v0) and np.array_equal(omega, w0)


@pytest.mark.parametrize("name", ["thesis-4.4", "thesis-4.3.2"])
def test_the_general_core_gives_the_chapter_4_core_s_bits(name: str) -> None:
    """The same law as a group of GeneralCore (the path of every mixed or plug-in formation)."""
    s = swarm.load_scenario(name)
    fast = s.core()
    assert type(fast) is FormationCore
    n = s.size
    general = GeneralCore(
        bound_laws(s, range(n)),
        plant_rows(s),
        s.reference.trajectory,
        s.reference.shape,
        s.reference.heading,
        s.formation_gains(),
        extra_gains(s),
        s.limits.actuator_limits(),
        range(n),
    )
    (_, a), (_, b) = tick(s, fast), tick(s, general)
    for field in ("v", "omega", "v_applied", "omega_applied", "q_next"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field


def test_a_chapter_3_law_object_is_the_thesis_function() -> None:
    s = swarm.load_scenario("thesis-6.2")
    core = s.core()
    obs = core.observe(0.7, s.initial_full_states)
    nbrs = core.all_visible(obs, graph(s))
    v, omega, _, _ = core.inputs(obs, nbrs)
    g = core.gains_for(nbrs)
    assert nbrs.theta is not None
    x = CascadeInputs(
        robot_frame(obs.e, obs.theta_e, obs.q[:, 2]),
        obs.v_d,
        obs.omega_d,
        robot_frame(nbrs.e, nbrs.theta_e, nbrs.theta),
    )
    c = np.column_stack((core.c_e, core.c_theta))
    v0, w0 = kinematic_cascade(x, CascadeGains(c, np.concatenate((g.c_sigma, g.c_theta_pair[..., None]), axis=-1)))
    assert np.array_equal(v, v0) and np.array_equal(omega, w0)


def test_plant_models_step_a_mixed_batch_as_the_plants_own_integrators() -> None:
    s = swarm.load_scenario("mixed-formation")
    rows = plant_rows(s)
    state = s.initial_full_states
    rng = np.random.default_rng(3)
    u1, u2 = rng.uniform(0.05, 0.2, s.size), rng.uniform(-0.3, 0.3, s.size)
    out = plant_step(rows, state, u1, u2, s.dt_s)
    car, uni = np.flatnonzero(rows.carlike), np.flatnonzero(~rows.carlike)
    assert car.size and uni.size
    assert np.array_equal(out.state[uni, :3], unicycle_step(state[uni, :3], u1[uni], u2[uni], s.dt_s))
    ref = carlike_step(
        state[car],
        u1[car],
        u2[car],
        s.dt_s,
        rows.wheelbase_m[car],
        rows.phi_max_rad[car][0],
        DEFAULT_TOL_M,
        per_robot=True,
    )
    assert np.array_equal(out.state[car], ref.q) and np.array_equal(out.error_bound_m[car], ref.error_bound_m)
