"""The pure core: B robots in one step equal B single-robot steps, and the formation tick of old."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.core.errors import heading_error, tracking_error
from swarm.core.gains import FormationGains, formation_gains_on
from swarm.core.graph import BoolArray
from swarm.core.laws import LawConfig, LocalInputs
from swarm.core.plant import ActuatorLimits, unicycle_step
from swarm.core.step import Neighbours
from swarm.scenario import Scenario

from .helpers import scenario

LAWS = [
    {"name": "tracking-coordination"},
    {"name": "angular-synchronisation"},
    {"name": "pure-coordination"},
    {"name": "saturated", "alpha": {"kind": "tanh", "bound": 0.2}, "beta": {"kind": "atan", "bound": 1.0}},
    {
        "name": "saturated-pure-coordination",
        "alpha": {"kind": "clip", "bound": 0.3},
        "beta": {"kind": "tanh", "bound": 1.0},
        "normaliser": "per-edge",
    },
]


def legacy_formation_tick(
    law: LawConfig,
    gains: FormationGains,
    adjacency: BoolArray,
    limits: ActuatorLimits,
    q: np.ndarray,
    p_d: np.ndarray,
    theta_d: np.ndarray,
    v_d: np.ndarray,
    omega_d: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """The simulator's tick as it was before the core (swarm/sim/tick.py at d2b1389), kept as an oracle."""
    e = tracking_error(p_d, q[:, :2])
    theta_e = heading_error(theta_d, q[:, 2])
    n = q.shape[0]
    inputs = LocalInputs(
        q[:, 2], e, theta_e, v_d, omega_d, np.broadcast_to(e, (n, n, 2)), np.broadcast_to(theta_e, (n, n))
    )
    v, omega = law(inputs, formation_gains_on(gains, adjacency))
    v_app, w_app = limits.apply(v, omega)
    return e, theta_e, v, omega, v_app, w_app


@st.composite
def formations(draw: st.DrawFn) -> tuple[Scenario, np.ndarray, BoolArray, float]:
    n = draw(st.integers(2, 6))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    law = LAWS[draw(st.integers(0, len(LAWS) - 1))]
    s = scenario(
        law=law,
        robots=[{"id": i, "initial": [0.0, 0.0, 0.0]} for i in range(1, n + 1)],
        reference={
            "trajectory": {"kind": "circle", "centre": [0.0, 0.0], "radius_m": 2.0, "rate_rad_s": 0.2},
            "shape": {"kind": "constant", "offsets_m": rng.uniform(-1, 1, (n, 2)).tolist()},
        },
        gains={
            "c_e": rng.uniform(0.1, 3, 2).tolist(),
            "c_theta": float(rng.uniform(0.1, 3)),
            "c_sigma": rng.uniform(0.1, 3, 2).tolist(),
            "c_theta_pair": float(rng.uniform(0, 1)),
        },
        graph={"kind": "all-to-all"},
        limits={"v_max_m_s": 0.5, "omega_max_rad_s": 2.0},
    )
    q = np.column_stack([rng.uniform(-3, 3, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    upper = np.triu(rng.random((n, n)) < 0.6, 1)
    return s, q, upper | upper.T, float(rng.uniform(0, 30))


@settings(max_examples=60, deadline=None)
@given(formations())
def test_core_with_every_state_visible_equals_the_old_formation_tick(
    f: tuple[Scenario, np.ndarray, BoolArray, float],
) -> None:
    s, q, adj, t = f
    core = s.core()
    obs = core.observe(t, q)
    cmd = core.act(obs, core.all_visible(obs, adj), 0.01)
    want = legacy_formation_tick(
        s.law, s.formation_gains(), adj, s.limits.actuator_limits(), q, obs.p_d, obs.theta_d, obs.v_d, obs.omega_d
    )
    for got, exp in zip((obs.e, obs.theta_e, cmd.v, cmd.omega, cmd.v_applied, cmd.omega_applied), want, strict=True):
        np.testing.assert_array_equal(got, exp)
    np.testing.assert_array_equal(cmd.q_next, unicycle_step(q, cmd.v_applied, cmd.omega_applied, 0.01))
    # A runner whose plants integrate asks for no prediction: the same inputs, no q_next.
    bare = core.act(obs, core.all_visible(obs, adj), 0.01, predict=False)
    assert bare.q_next is None
    for a, b in ((bare.v, cmd.v), (bare.omega, cmd.omega), (bare.v_applied, cmd.v_applied)):
        np.testing.assert_array_equal(a, b)


@settings(max_examples=60, deadline=None)
@given(formations())
def test_a_batch_of_b_robots_equals_b_single_robot_steps(f: tuple[Scenario, np.ndarray, BoolArray, float]) -> None:
    """Each robot alone, with only its neighbours' errors in its slots, gives what the batch gives."""
    s, q, adj, t = f
    n = s.size
    whole = s.core()
    obs_all = whole.observe(t, q)
    rows = [[(j, *obs_all.e[j], obs_all.theta_e[j]) for j in np.flatnonzero(adj[i])] for i in range(n)]
    batch = whole.act(obs_all, Neighbours.from_lists(rows), 0.02)
    for i in range(n):
        one = s.core([i])
        obs = one.observe(t, q[i : i + 1])
        cmd = one.act(obs, Neighbours.from_lists([rows[i]]), 0.02)
        np.testing.assert_allclose(cmd.v, batch.v[i : i + 1], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(cmd.omega, batch.omega[i : i + 1], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(cmd.q_next, batch.q_next[i : i + 1], rtol=1e-12, atol=1e-12)
    # And the compact slots equal the simulator's all-N slots masked by the graph.
    full = whole.act(obs_all, whole.all_visible(obs_all, adj), 0.02)
    np.testing.assert_allclose(batch.q_next, full.q_next, rtol=1e-12, atol=1e-12)


def test_empty_slots_add_nothing() -> None:
    s = scenario()
    core = s.core()
    q = np.array([[0.1, 0.2, 0.3], [1.0, -1.0, 2.0], [0.5, 0.5, -1.0]])
    obs = core.observe(1.0, q)
    alone = core.act(obs, Neighbours.none(3), 0.01)
    padded = core.act(obs, Neighbours(np.full((3, 2), -1), np.ones((3, 2, 2)), np.ones((3, 2))), 0.01)
    np.testing.assert_array_equal(alone.v, padded.v)
    np.testing.assert_array_equal(alone.omega, padded.omega)
