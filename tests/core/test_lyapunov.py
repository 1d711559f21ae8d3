"""V non-increasing on fixed graphs, and the per-edge normaliser against the thesis's (docs/theory.md §6.2)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.core.gains import formation_gains_on
from swarm.core.metrics import lyapunov
from swarm.results import run_metrics
from swarm.scenario import Scenario
from swarm.sim import simulate

from .helpers import scenario

LAWS = {
    "tracking-coordination": {"name": "tracking-coordination"},
    "angular-synchronisation": {"name": "angular-synchronisation"},
    "pure-coordination": {"name": "pure-coordination"},
    "saturated-per-edge": {
        "name": "saturated",
        "alpha": {"kind": "tanh", "bound": 0.6},
        "beta": {"kind": "tanh", "bound": 0.8},
        "normaliser": "per-edge",
    },
}


@st.composite
def formations(draw: st.DrawFn, law: str) -> Scenario:
    n = draw(st.integers(2, 4))
    pairs = [(i, j) for i in range(1, n + 1) for j in range(i + 1, n + 1)]
    chosen = draw(st.lists(st.sampled_from(pairs), min_size=1, unique=True))
    gain = st.floats(0.3, 4.0)
    edges = [{"between": list(p), "c_sigma": [draw(gain), draw(gain)], "c_theta": draw(gain)} for p in chosen]
    offsets = [[draw(st.floats(-0.5, 0.5)), draw(st.floats(-0.5, 0.5))] for _ in range(n)]
    if draw(st.booleans()):
        shape = {"kind": "constant", "offsets_m": offsets}
    else:
        shape = {
            "kind": "sinusoidal",
            "offsets_m": offsets,
            "amplitudes_m": [[0.0, 0.1]] * n,
            "frequency_rad_s": draw(st.floats(0.1, 0.5)),
        }
    robots = [
        {"id": i + 1, "initial": [draw(st.floats(-2, 2)), draw(st.floats(-2, 2)), draw(st.floats(-3.1, 3.1))]}
        for i in range(n)
    ]
    return scenario(
        law=LAWS[law],
        robots=robots,
        graph={"kind": "edges", "edges": edges},
        reference={
            "trajectory": {
                "kind": "circle",
                "centre": [0, 0],
                "radius_m": 1.5,
                "rate_rad_s": draw(st.sampled_from([0.2, -0.3])),
            },
            "shape": shape,
        },
        gains={"c_e": [[draw(gain), draw(gain)] for _ in range(n)], "c_theta": draw(gain)},
        duration_s=4.0,
        dt_s=0.02,
    )


def check_non_increasing(s: Scenario) -> None:
    run = simulate(s, "continuous")
    v = run_metrics(run, s)["V"]
    assert np.all(np.diff(v) <= 1e-8 * (1 + v[:-1])), f"V rose by {np.max(np.diff(v)):.3g}"
    assert v[-1] < v[0]


@settings(max_examples=6)
@given(formations("tracking-coordination"))
def test_v_non_increasing_tracking_coordination(s: Scenario) -> None:
    check_non_increasing(s)


@settings(max_examples=6)
@given(formations("angular-synchronisation"))
def test_v_non_increasing_angular_synchronisation(s: Scenario) -> None:
    check_non_increasing(s)


@settings(max_examples=6)
@given(formations("pure-coordination"))
def test_v_non_increasing_pure_coordination(s: Scenario) -> None:
    check_non_increasing(s)


@settings(max_examples=6)
@given(formations("saturated-per-edge"))
def test_v_non_increasing_saturated_per_edge(s: Scenario) -> None:
    check_non_increasing(s)


def v_rate(s: Scenario, q: np.ndarray, h: float = 1e-6) -> float:
    """dV/dt at state q and t = 0, by central differences along the exact closed-loop flow."""
    from swarm.core.plant import unicycle_rate

    g = s.formation_gains()
    assert g.adjacency is not None
    core = s.core()

    def V(t: float, qq: np.ndarray) -> float:
        obs = core.observe(t, qq)
        return float(lyapunov(s.law, obs.e, obs.theta_e, g.c_e, formation_gains_on(g, g.adjacency).c_sigma))

    obs = core.observe(0.0, q)
    v, omega, _, _ = core.inputs(obs, core.all_visible(obs, g.adjacency))
    dq = unicycle_rate(q, v, omega)
    return (V(h, q + h * dq) - V(-h, q - h * dq)) / (2 * h)


def star(normaliser: str) -> Scenario:
    """Robot 1 joined to 2, 3, 4: its normaliser differs from theirs."""
    small = {"kind": "tanh", "bound": 0.05}
    return scenario(
        law={"name": "saturated", "alpha": small, "beta": small, "normaliser": normaliser},
        robots=[{"id": i, "initial": [0, 0, 0]} for i in range(1, 5)],
        reference={
            "trajectory": {"kind": "line", "start": [0, 0], "velocity_m_s": [2.0, 0.0]},
            "shape": {"kind": "constant", "offsets_m": [[0, 0], [0, 1], [0, -1], [1, 0]]},
        },
        graph={"kind": "edges", "edges": [{"between": [1, k]} for k in (2, 3, 4)]},
        gains={"c_e": [0.2, 0.2], "c_sigma": [5.0, 5.0]},
    )


def test_per_edge_normaliser_decreases_v_where_the_thesis_form_can_increase_it() -> None:
    rng = np.random.default_rng(1)
    thesis, per_edge = star("thesis"), star("per-edge")
    worst_thesis, worst_edge = -np.inf, -np.inf
    for _ in range(300):
        q = np.column_stack([rng.uniform(-3, 3, (4, 2)), rng.uniform(-np.pi, np.pi, 4)])
        worst_thesis = max(worst_thesis, v_rate(thesis, q))
        worst_edge = max(worst_edge, v_rate(per_edge, q))
    assert worst_thesis > 1e-3  # (4.50)'s dV/dt can be positive with the printed (4.41)
    assert worst_edge <= 1e-7  # the per-edge form makes (4.52) exact
