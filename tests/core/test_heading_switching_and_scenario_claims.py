"""Issue 12, the core fixes found by an independent check: each with the test that would have caught it.

(a) the reversible heading, (b) range-graph switches in continuous mode, (d) the scenario comments'
edge counts. (c), the commanded and applied input maxima in thesis-4.3.3's summary, is checked in
test_thesis_scenarios.py, on the one thesis-4.3.3 run that file's other claims use.
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from swarm.core.graph import edge_list
from swarm.core.reference import Circle, ConstantShape, Sinusoid, centre_state, desired_states
from swarm.core.reference import desired as desired_module
from swarm.scenario import RangeGraph, list_scenarios, load_scenario
from swarm.scenario.demo import switching_demo
from swarm.sim import simulate
from swarm.sim.events import integrate

SCENARIOS = Path(__file__).parents[2] / "swarm" / "scenario" / "scenarios"


def wrapped_steps(theta: np.ndarray) -> np.ndarray:
    return np.abs(np.angle(np.exp(1j * np.diff(theta, axis=0))))


# (a) The reversible heading ---------------------------------------------------------------------

coordinate = st.one_of(st.just(0.0), st.floats(-0.7, -0.05), st.floats(0.05, 0.7))
#: Sinusoids (x = vx t, y = vy t + A sin(f t + phase)) whose smallest radius of curvature,
#: about vx^2 / (A f^2), lies inside the offsets (as in Section 6.4), so desired points reverse.
sinusoids = st.builds(
    lambda vx, vy, amp, radius, phase: Sinusoid(
        start=(0.0, 0.0),
        velocity_m_s=(vx, vy),
        amplitude_m=amp,
        frequency_rad_s=vx / math.sqrt(amp * radius),
        phase_rad=phase,
    ),
    st.floats(0.01, 0.05),
    st.one_of(st.just(0.0), st.floats(-0.01, 0.01)),
    st.floats(0.005, 0.03),
    st.floats(0.05, 0.6),
    st.floats(0.0, 2 * math.pi),
)
SECTION_6_4 = Sinusoid(start=(0.0, 0.0), velocity_m_s=(0.025, 0.0), amplitude_m=0.015, frequency_rad_s=math.pi / 6)
circles = st.builds(
    lambda r, rate, sign: Circle(centre=(0.0, 0.0), radius_m=r, rate_rad_s=sign * rate),
    st.floats(0.1, 3.0),
    st.floats(0.05, 0.5),
    st.sampled_from([-1.0, 1.0]),
)


@settings(max_examples=40)
@example(trajectory=SECTION_6_4, offsets=[(0.1, 0.6), (0.0, 0.6), (-0.3, -0.45)])
@given(
    trajectory=st.one_of(sinusoids, circles),
    offsets=st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=3),
)
def test_reversible_theta_d_is_continuous_wherever_v_d_is_not_zero(trajectory, offsets) -> None:  # type: ignore[no-untyped-def]
    """theta^d turns by the integral of omega^d (3.4) wherever |v^d| > 0, and v^d changes sign
    only through 0: no jump of pi, whatever the signs of l_x and l_y.

    "|v^d| > 0" is |v^d| > 20 h |p^d''| locally (h = 1 ms, the branch grid): the documented
    resolution, below which a turn faster than pi/2 per h counts as a reversal.
    """
    shape = ConstantShape(offsets_m=offsets)
    dt = 7e-4  # off the branch grid
    t = np.arange(0.0, 20.0, dt)
    d = desired_states(trajectory, shape, t, "reversible")
    accel = np.linalg.norm(np.diff(d.p, 2, axis=0), axis=-1) / dt**2  # at t_1 .. t_T-2
    accel = np.maximum(np.pad(accel, ((1, 0), (0, 0)), mode="edge"), np.pad(accel, ((0, 1), (0, 0)), mode="edge"))
    speed = np.minimum(np.abs(d.v[1:]), np.abs(d.v[:-1]))
    moving = speed > np.maximum(20 * 1e-3 * accel, 1e-9)
    turn = np.angle(np.exp(1j * (np.diff(d.theta, axis=0) - dt * (d.omega[1:] + d.omega[:-1]) / 2)))
    assert np.all(np.abs(turn[moving]) < 0.05)
    assert np.all(np.sign(d.v[1:])[moving] == np.sign(d.v[:-1])[moving])
    # theta^d is a heading of the desired point's motion: theta^d or theta^d + pi is atan2(p^d').
    fwd = desired_states(trajectory, shape, t, "forward")
    same = np.abs(np.cos(d.theta - fwd.theta))[np.abs(d.v) > 1e-9]
    np.testing.assert_allclose(same, 1.0, atol=1e-9)


def test_reversible_6_4_path_with_a_two_component_offset_keeps_theta_d_continuous() -> None:
    """Regression: on thesis-6.4's path with l = (0.1, 0.6) theta^d jumped by pi within 0.5 ms at
    t ~ 11.44 s while v^d went -0.004 -> +0.004 m/s (the branch followed the sign of the velocity
    along theta_vc^d). The desired velocity never vanishes there: reversible equals forward."""
    path = load_scenario("thesis-6.4").reference.trajectory
    shape = ConstantShape(offsets_m=[(0.1, 0.6)])
    t = np.arange(0.0, 20.0, 1e-4)
    d = desired_states(path, shape, t, "reversible")
    near = (t > 11.3) & (t < 11.6)
    assert wrapped_steps(d.theta[near]).max() < 0.01
    assert wrapped_steps(d.theta).max() < 0.01
    assert d.v.min() > 0.004  # no sign change: |v^d| dips to 0.0043 m/s and comes back
    fwd = desired_states(path, shape, t, "forward")
    np.testing.assert_allclose(np.cos(d.theta - fwd.theta), 1.0, atol=1e-12)
    np.testing.assert_allclose(d.v, fwd.v, atol=0)


def test_reversible_6_4_as_shipped_is_unchanged() -> None:
    """thesis-6.4's offsets lie on the axes: the arms' robots (l_x = 0) keep theta^d within pi/2 of
    theta_vc^d and reverse v^d where it passes through zero (robots 1, 3, 5, 7, 9, 11, as its
    comment says), the others (l_y = 0) never reverse."""
    s = load_scenario("thesis-6.4")
    t = np.arange(0.0, 60.0, 1e-3)
    d = desired_states(s.reference.trajectory, s.reference.shape, t, "reversible")
    th_vc = centre_state(s.reference.trajectory, t).theta
    lateral = np.array([lx == 0 for lx, _ in s.reference.shape.offsets_m])
    assert np.all(np.cos(d.theta[:, lateral] - th_vc[:, None]) > 0)
    reverses = (np.diff(np.sign(d.v), axis=0) != 0).any(axis=0)
    assert np.flatnonzero(reverses).tolist() == [0, 2, 4, 6, 8, 10]
    assert np.all(d.v[:, ~lateral] > 0)
    # Through each reversal v^d passes through zero: no jump in v^d on the 1 ms grid.
    assert np.abs(np.diff(d.v, axis=0)).max() < 1e-3


def test_reversible_is_deterministic_for_a_single_t() -> None:
    """The branch is a function of (trajectory, shape, t): one t, any grid, a fresh cache, a copy
    of the models and one robot alone all give the same theta^d, v^d (also inside reversals)."""
    s = load_scenario("thesis-6.4")
    traj, shape = s.reference.trajectory, s.reference.shape
    grid = np.arange(0.0, 20.0, 3.7e-4)
    full = desired_states(traj, shape, grid, "reversible")
    # Times where some robot reverses, and the grid times around them.
    k = np.flatnonzero((np.diff(np.sign(full.v), axis=0) != 0).any(axis=1))
    picks = np.unique(np.concatenate([k - 1, k, k + 1, [0, 1000, grid.size - 1]]))
    desired_module._TABLES.clear()
    one_robot = shape.robots([4])
    for i in picks:
        one = desired_states(traj, shape, grid[i : i + 1], "reversible")
        np.testing.assert_array_equal(one.theta[0], full.theta[i])
        np.testing.assert_array_equal(one.v[0], full.v[i])
        alone = desired_states(traj, one_robot, grid[i : i + 1], "reversible")
        np.testing.assert_array_equal(alone.theta[0, 0], full.theta[i, 4])
    copy = desired_states(traj.model_copy(), shape.model_copy(), grid[::-1], "reversible")
    np.testing.assert_array_equal(copy.theta[::-1], full.theta)
    np.testing.assert_array_equal(copy.v[::-1], full.v)


# (b) Range-graph switches in continuous mode ----------------------------------------------------


def _approach_and_repel(t: float, x: np.ndarray, adjacency: np.ndarray) -> np.ndarray:
    """Robot 2 on the x axis runs at robot 1 (at rest at 0) without an edge, away from it with one."""
    rate = np.zeros(6)
    rate[3] = 1.0 if adjacency[0, 1] else -1.0
    return rate


def test_switches_are_located_where_the_distance_crosses_its_threshold() -> None:
    """R = 1, h = 0.1, from d = 2 at 1 m/s: added at t = 1 (d = R), removed at 1.1 (d = R + h), ..."""
    events: list[dict[str, object]] = []
    grid = np.arange(40) * 0.05
    graph = RangeGraph(radius_m=1.0, hysteresis_m=0.1)
    samples, x, adj = integrate(
        _approach_and_repel, (0.0, 1.95), np.array([0, 0, 0, 2.0, 0, 0]), np.zeros((2, 2), bool), graph, grid, events
    )
    times = [float(e["t"]) for e in events]  # type: ignore[arg-type]
    np.testing.assert_allclose(times, [1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9], atol=1e-12)
    assert [e["kind"] for e in events] == ["edge-added", "edge-removed"] * 5
    assert not adj[0, 1] and abs(x[3] - 1.05) < 1e-12
    on = {round(t, 6): bool(a[0, 1]) for t, _, a in samples}
    assert (on[0.5], on[1.05], on[1.15], on[1.25], on[1.95]) == (False, True, False, True, False)
    np.testing.assert_allclose([y[3] for t, y, _ in samples if round(t, 6) in (0.5, 1.05, 1.15)], [1.5, 1.05, 1.05])


def test_a_chattering_range_graph_is_refused_in_continuous_mode() -> None:
    """With h = 0 the same pair would switch back at once, forever (a sliding mode)."""
    with pytest.raises(RuntimeError, match=r"chatters: edge \(1, 2\).*hysteresis_m > 0"):
        integrate(
            _approach_and_repel,
            (0.0, 2.0),
            np.array([0, 0, 0, 2.0, 0, 0]),
            np.zeros((2, 2), bool),
            RangeGraph(radius_m=1.0, hysteresis_m=0.0),
            np.arange(0.0, 2.0, 0.1),
            [],
        )


def test_continuous_range_scenario_does_not_depend_on_the_output_dt() -> None:
    """demo-switching with 7 robots, first 2.5 s (4 edges removed): dt = 10 ms against 1 ms.

    Measured: 5e-16 m with switches located as events. When the graph was re-evaluated at output
    ticks only, dt = 10 ms was 0.26 mm off (here and over the whole 40 s) and 1 ms 0.043 mm: the
    two grids would then differ by ~0.2 mm, far above the 1e-8 m asserted.
    """
    s = switching_demo(7).replace(duration_s=2.5)
    coarse = simulate(s.replace(dt_s=0.01), "continuous")
    fine = simulate(s.replace(dt_s=0.001), "continuous")
    diff = np.linalg.norm(coarse.q[..., :2] - fine.q[::10, :, :2], axis=-1)
    print(f"\ndemo-switching, continuous, dt = 10 ms against 1 ms: {diff.max():.1e} m")
    assert diff.max() < 1e-8
    switches = [(e["t"], e["kind"], e["agents"]) for e in coarse.events if e["t"] != 0]
    assert len(switches) == 4
    for a, b in zip(switches, [(e["t"], e["kind"], e["agents"]) for e in fine.events if e["t"] != 0], strict=True):
        assert a[1:] == b[1:] and abs(float(a[0]) - float(b[0])) < 1e-9  # type: ignore[arg-type]


# (d) Edge counts in the scenarios' comments -----------------------------------------------------


def comment_of(name: str) -> str:
    text = (SCENARIOS / f"{name}.toml").read_text()
    return "\n".join(line[1:] for line in text.splitlines() if line.startswith("#"))


SHIPPED = [p.stem for p in sorted(SCENARIOS.glob("*.toml"))]


@pytest.mark.parametrize("name", SHIPPED)
def test_edge_counts_claimed_in_scenario_comments_hold(name: str) -> None:
    assert name in list_scenarios()
    s = load_scenario(name)
    adjacency = s.formation_gains().adjacency
    claims = re.findall(r"\b(\d+|no) edges\b", comment_of(name))
    if adjacency is None:
        assert not claims, f"{name}: a range graph has no fixed edge count"
        return
    for claim in claims:
        assert (0 if claim == "no" else int(claim)) == len(edge_list(adjacency)), f"{name}: '{claim} edges'"


def test_6_4_comment_describes_its_twelve_edges() -> None:
    """The graph bullet of thesis-6.4's comment names every edge by its chains (1-2-3-4-1, 1-5-9, ...)."""
    comment = comment_of("thesis-6.4")
    bullet = comment[comment.index("- Graph") : comment.index("- The path")]
    chains = [[int(k) for k in c.split("-")] for c in re.findall(r"\d+(?:-\d+)+", bullet)]
    described = {tuple(sorted((a - 1, b - 1))) for c in chains for a, b in zip(c, c[1:], strict=False)}
    data = tomllib.loads((SCENARIOS / "thesis-6.4.toml").read_text())
    assert len(data["graph"]["edges"]) == 12
    assert described == set(edge_list(load_scenario("thesis-6.4").formation_gains().adjacency))
    assert "12 edges" in bullet
