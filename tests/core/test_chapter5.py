"""Chapter 5, car-like robots: the plant (5.1), the reference (5.3)-(5.4), the law (5.19), (5.35)-(5.36),
its Lyapunov function and the conditions of Theorem 5.2.1 / Corollary 5.2.2."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from swarm.core.carlike import SimulatedCarLikes, carlike_rate, carlike_step
from swarm.core.errors import heading_error
from swarm.core.laws.chapter5 import (
    CarLikeGains,
    CarLikeInputs,
    error_rate,
    speed_law,
    steering_law,
)
from swarm.core.laws.chapter5.backstepping import dcosc, dsinc
from swarm.core.laws.chapter5.closed_loop import CarLikeFormation, simulate_continuous, simulate_sampled
from swarm.core.laws.chapter5.conditions import (
    check_assumption_1,
    check_chi,
    check_connected,
    check_feedforward_speed,
    check_formation,
    check_initial_steering,
    check_positive_gains,
    check_smooth_reference,
    check_speed_bound,
    check_steering_rate_feedforward,
    check_symmetric_gains,
    check_wheelbase,
    reference_extremes,
)
from swarm.core.laws.chapter5.desired import carlike_desired_states, steering_rate_5_4
from swarm.core.laws.saturation import Saturation
from swarm.core.plant import ActuatorLimits
from swarm.core.reference import (
    ArcSegment,
    Circle,
    ConstantShape,
    LineSegment,
    Piecewise,
    Sinusoid,
    SinusoidalShape,
    desired_states,
)

# The thesis's (3.56)-(3.57) trajectory and Section 6.2's triangle.
TRAJ_3_56 = Sinusoid(
    start=(-1.2, -0.7), velocity_m_s=(0.05, 0.025), amplitude_m=0.1, frequency_rad_s=0.3, phase_rad=math.pi / 2
)
TRIANGLE = ConstantShape(offsets_m=[(-0.15, -0.15 / 3**0.5), (0.15, -0.15 / 3**0.5), (0.0, 0.3 / 3**0.5)])
CIRCLE = Circle(centre=(0.0, 0.0), radius_m=1.5, rate_rad_s=0.2)
WAVY = SinusoidalShape(
    offsets_m=[(0.0, 0.3), (0.3, -0.2), (-0.3, -0.2)],
    amplitudes_m=[(0.0, 0.1), (0.05, 0.0), (0.0, 0.0)],
    frequency_rad_s=0.4,
)
# The triangle breathing (a time-varying shape), gentle enough that |phi^d| <= 0.59 rad on (3.56).
BREATHING = SinusoidalShape(
    offsets_m=TRIANGLE.offsets_m, amplitudes_m=[(0.0, 0.03), (0.03, 0.0), (0.0, 0.0)], frequency_rad_s=0.2
)
SECTION_6_2_START = np.array([[-1.25, -0.76, 0.0, 0.0], [-1.05, -0.60, 0.0, 0.0], [-1.25, -0.46, 0.0, 0.0]])


def reference_step(q: np.ndarray, v: float, w: float, dt: float, l: float, phi_max: float) -> np.ndarray:
    """(5.1) over dt by DOP853 at rtol 1e-13, the steering stopped at +-phi_max (the event split off)."""

    def f(omega: float):
        return lambda t, x: [v * np.cos(x[2]), v * np.sin(x[2]), v * np.tan(x[3]) / l, omega]

    t_stop = (math.copysign(phi_max, w) - q[3]) / w if w != 0 else math.inf
    if t_stop >= dt:
        return solve_ivp(f(w), (0, dt), q, method="DOP853", rtol=1e-13, atol=1e-14).y[:, -1]
    x1 = solve_ivp(f(w), (0, t_stop), q, method="DOP853", rtol=1e-13, atol=1e-14).y[:, -1]
    x1[3] = math.copysign(phi_max, w)
    return solve_ivp(f(0.0), (t_stop, dt), x1, method="DOP853", rtol=1e-13, atol=1e-14).y[:, -1]


# --- the plant ---------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-3.1, 3.1),
    st.floats(-1.45, 1.45),
    st.floats(-2.0, 2.0),
    st.sampled_from([0.0, 1e-10, -3e-6, 0.3, -1.0, 4.0, -8.0]),
    st.sampled_from([0.05, 0.1, 0.5]),
    st.sampled_from([0.01, 0.05, 0.2]),
    st.sampled_from([None, 1, 3]),
)
def test_plant_step_meets_its_error_bound(
    th: float, ph: float, v: float, w: float, l: float, dt: float, substeps: int | None
) -> None:
    q = np.array([0.3, -0.2, th, ph])
    step = carlike_step(q, v, w, dt, l, phi_max_rad=1.5, substeps=substeps)
    ref = reference_step(q, v, w, dt, l, 1.5)
    err = float(np.hypot(*(step.q[0, :2] - ref[:2])))
    assert err <= step.error_bound_m[0] + 2e-12, (err, step.error_bound_m[0], step.substeps)
    assert abs(heading_error(ref[2], step.q[0, 2])) < 1e-10  # theta and phi are exact
    assert step.q[0, 3] == pytest.approx(ref[3], abs=1e-12)
    if substeps is None:  # the default tolerance is met unless the sub-step cap (4096) bites
        assert step.error_bound_m[0] <= 1e-9 or step.substeps == 4096


def test_plant_bound_is_second_order_and_tight() -> None:
    q = np.array([0.0, 0.0, 0.0, 0.3])
    ref = reference_step(q, 1.0, 3.0, 0.2, 0.1, 1.5)
    ratios, errs = [], []
    for m in (1, 2, 4, 8, 16, 32):
        step = carlike_step(q, 1.0, 3.0, 0.2, 0.1, substeps=m)
        errs.append(float(np.hypot(*(step.q[0, :2] - ref[:2]))))
        ratios.append(errs[-1] / step.error_bound_m[0])
    assert all(0.3 < r <= 1.0 for r in ratios), ratios  # met, and within a factor ~2 of the truth
    assert all(3.8 < a / b < 4.2 for a, b in zip(errs, errs[1:], strict=False))  # O(h^2)


def test_plant_open_loop_errors_add_up_to_the_accumulated_bound() -> None:
    rng = np.random.default_rng(5)
    plant = SimulatedCarLikes([[0.0, 0.0, 0.4, -0.2]], wheelbase_m=0.1, phi_max_rad=1.5, tol_m=1e-7)
    q_ref = plant.state[0]
    for _ in range(60):
        v, w = rng.uniform(-0.5, 1.0), rng.uniform(-4.0, 8.0)  # drifts to the stop
        plant.command([v], [w], 0.05)
        q_ref = reference_step(q_ref, v, w, 0.05, 0.1, 1.5)
    err = float(np.hypot(*(plant.pose[0, :2] - q_ref[:2])))
    assert plant.stop_hits[0] > 0  # the run did meet the stop, and the bound still holds
    assert err <= plant.error_bound_m[0] + 1e-11, (err, plant.error_bound_m[0])
    assert plant.error_bound_m[0] <= 60 * 1e-7


def test_plant_protocol_limits_stop_and_displacement() -> None:
    plant = SimulatedCarLikes([[0.0, 0.0, 0.0], [1.0, 1.0, 0.5]], wheelbase_m=0.2, limits=ActuatorLimits(0.5, 2.0))
    assert plant.pose.shape == (2, 3) and plant.phi.tolist() == [0.0, 0.0]
    plant.command(np.array([1.0, 0.0]), np.array([50.0, -50.0]), 1.0)  # clipped to 0.5 m/s, +-2 rad/s
    assert plant.phi == pytest.approx([plant.phi_max_rad, -plant.phi_max_rad])  # both met the stop
    assert plant.stop_hits.tolist() == [1, 1]
    np.testing.assert_allclose(plant.pose[1], [1.0, 1.0, 0.5])  # v = 0: steering turns, the robot does not move
    before = plant.state
    plant.displace(0, 0.5, -0.25)
    np.testing.assert_allclose(plant.state[0], before[0] + [0.5, -0.25, 0.0, 0.0])
    with pytest.raises(ValueError, match="singular"):
        SimulatedCarLikes([[0.0, 0.0, 0.0, math.pi / 2]], wheelbase_m=0.1)
    np.testing.assert_allclose(carlike_rate([0, 0, 0, math.pi / 4], 2.0, 0.3, 0.5), [2.0, 0.0, 4.0, 0.3])


# --- the reference (5.3)-(5.4) -----------------------------------------------------------------


@pytest.mark.parametrize("traj,shape", [(TRAJ_3_56, TRIANGLE), (CIRCLE, WAVY), (TRAJ_3_56, WAVY)])
def test_desired_states_are_consistent_with_5_1_and_5_4(traj: Sinusoid | Circle, shape: ConstantShape) -> None:
    l, t, h = 0.1, np.linspace(0.0, 40.0, 401), 1e-4
    d = carlike_desired_states(traj, shape, t, l)
    # Position, heading, speed and heading rate are Chapter 4's (4.2), (3.4).
    c4 = desired_states(traj, shape, t)
    np.testing.assert_allclose(d.p, c4.p, atol=1e-14)
    np.testing.assert_allclose(heading_error(c4.theta, d.theta), 0.0, atol=1e-13)
    np.testing.assert_allclose(d.v, c4.v, atol=1e-15)
    np.testing.assert_allclose(d.heading_rate, c4.omega, atol=1e-14)
    # theta^d' = (v^d / l) tan phi^d (5.1), and omega^d is (5.4) with its third derivatives.
    np.testing.assert_allclose(d.v * np.tan(d.phi) / l, d.heading_rate, atol=1e-14)
    np.testing.assert_allclose(steering_rate_5_4(d.velocity, d.acceleration, d.jerk, l), d.steering_rate, atol=1e-13)
    # Every derivative is the derivative (central differences).
    a, b = carlike_desired_states(traj, shape, t + h, l), carlike_desired_states(traj, shape, t - h, l)
    for name, rate in (
        ("p", "velocity"),
        ("velocity", "acceleration"),
        ("acceleration", "jerk"),
        ("phi", "steering_rate"),
        ("v", "v_rate"),
        ("heading_rate", "heading_accel"),
    ):
        fd = (getattr(a, name) - getattr(b, name)) / (2 * h)
        np.testing.assert_allclose(fd, getattr(d, rate), atol=1e-8, err_msg=name)


# --- the law ------------------------------------------------------------------------------------


def test_dcosc_and_dsinc() -> None:
    x = np.concatenate((np.linspace(-3, 3, 601), [0.0, 1e-9, -1e-5, 0.19999, 0.20001]))
    h = 1e-6
    for f, df in ((lambda y: (np.cos(y) - 1) / y, dcosc), (lambda y: np.sin(y) / y, dsinc)):
        big = np.abs(x) > 0.05
        np.testing.assert_allclose(df(x[big]), (f(x[big] + h) - f(x[big] - h)) / (2 * h), atol=1e-8)
    assert dcosc(0.0) == -0.5 and dsinc(0.0) == 0.0
    assert dsinc(0.19999) == pytest.approx(dsinc(0.20001), abs=1e-5)


def formation(n: int, rng: np.random.Generator, adjacency: np.ndarray, l: float = 0.2) -> CarLikeFormation:
    cp = np.triu(rng.uniform(0.3, 4.0, (n, n)), 1)
    return CarLikeFormation(
        trajectory=CIRCLE,
        shape=ConstantShape(offsets_m=rng.uniform(-0.5, 0.5, (n, 2)).tolist()),
        wheelbase_m=l,
        c_e=rng.uniform(0.3, 4.0, n),
        c_theta=rng.uniform(0.3, 4.0, n),
        c_z=rng.uniform(0.3, 4.0, n),
        c_pair=(cp + cp.T) * adjacency,
        chi=Saturation(kind="atan", bound=0.05),
    )


def test_zero_gain_slots_are_exact_and_agents_match_the_centralised_law() -> None:
    """Each robot as an agent (B = 1) with only its neighbours' slots, padded by zero-gain slots,
    gives the centralised (B = N) output, the e_j' it hears coming from the neighbours' own v_j."""
    rng = np.random.default_rng(3)
    n = 4
    adj = np.array([[0, 1, 0, 1], [1, 0, 1, 0], [0, 1, 0, 0], [1, 0, 0, 0]], dtype=bool)
    f = formation(n, rng, adj)
    t, x = 2.0, f.on_desired(2.0) + rng.uniform(-0.2, 0.2, (n, 4))
    full, cmd = f.command(t, x)
    g = f.gains
    speeds = speed_law(full, g)
    rates = error_rate(full, speeds)
    for i in range(n):
        nb = list(np.flatnonzero(adj[i]))
        slots = [*nb, 0, 0]  # two padding slots with zero gain
        gi = CarLikeGains(
            c_e=g.c_e[[i]],
            c_theta=g.c_theta[[i]],
            c_z=g.c_z[[i]],
            wheelbase_m=g.wheelbase_m[[i]],
            chi=g.chi,
            c_pair=np.array([[*g.c_pair[i, nb], 0.0, 0.0]]),
        )
        xi = CarLikeInputs(
            theta=full.theta[[i]],
            phi=full.phi[[i]],
            e=full.e[[i]],
            theta_e=full.theta_e[[i]],
            v_d=full.v_d[[i]],
            v_d_rate=full.v_d_rate[[i]],
            heading_rate_d=full.heading_rate_d[[i]],
            heading_accel_d=full.heading_accel_d[[i]],
            e_nbr=full.e[slots][None],
            e_rate_nbr=rates[slots][None],
        )
        out = steering_law(xi, gi)
        assert out.v[0] == pytest.approx(cmd.v[i], abs=1e-15)
        assert out.omega[0] == pytest.approx(cmd.omega[i], rel=1e-13, abs=1e-13)
    with pytest.raises(ValueError, match="e_rate_nbr"):
        steering_law(CarLikeInputs(**{**full.__dict__, "e_rate_nbr": None}), g)


def test_feedforward_is_exact_over_60_s() -> None:
    """Robots started on their desired states with every gain zero stay on them: ||e|| < 1e-9 m over 60 s
    ((3.56) with a breathing triangle; measured ~1e-12 m, theta ~3e-10 rad, phi ~3e-9 rad: DOP853's tolerance)."""
    n = 3
    zero = np.zeros(n)
    f = CarLikeFormation(
        TRAJ_3_56, BREATHING, 0.1, zero, zero, zero, np.zeros((n, n)), Saturation(kind="atan", bound=0.02)
    )
    t = np.linspace(0.0, 60.0, 121)
    x = simulate_continuous(f, f.on_desired(0.0), t, rtol=1e-8, atol=1e-10)
    d = f.desired(t)
    assert np.max(np.linalg.norm(d.p - x[..., :2], axis=-1)) < 1e-9
    assert np.max(np.abs(heading_error(d.theta, x[..., 2]))) < 5e-9
    assert np.max(np.abs(d.phi - x[..., 3])) < 5e-8


def test_phi_stays_inside_while_the_section_6_2_formation_converges() -> None:
    """Section 6.2's car-like setting (triangle on (3.56), c^e = 30, c_ij = 30, c^theta = 0.5, phi(0) = 0)
    with l = 0.1, c^z = 44 (Table 5.1) and chi = (0.04/pi) atan (sup 0.02 < min v^d = 0.0249 m/s; the
    printed chi breaks it): phi swings to ~1.43 rad in the first 0.1 s and never reaches pi/2."""
    n = 3
    f = CarLikeFormation(
        TRAJ_3_56,
        TRIANGLE,
        0.1,
        np.full(n, 30.0),
        np.full(n, 0.5),
        np.full(n, 44.0),
        30.0 * (1 - np.eye(n)),
        Saturation(kind="atan", bound=0.02),
    )
    assert (
        check_formation(
            f.trajectory,
            f.shape,
            0.1,
            f.c_e,
            f.c_theta,
            f.c_z,
            f.c_pair,
            ~np.eye(n, dtype=bool),
            f.chi,
            60.0,
            SECTION_6_2_START[:, 3],
        )
        == []
    )
    t = np.linspace(0.0, 10.0, 1001)
    x = simulate_continuous(f, SECTION_6_2_START, t, rtol=1e-9, atol=1e-11)
    phi_max = float(np.max(np.abs(x[..., 3])))
    assert 1.3 < phi_max < math.pi / 2 - 0.1
    v = np.array([f.lyapunov(tk, xk) for tk, xk in zip(t, x, strict=True)])
    assert np.all(np.diff(v) <= 1e-9 * (1 + v[:-1]))
    e = np.linalg.norm(f.desired(t).p - x[..., :2], axis=-1)
    assert np.all(e[-1] < 0.7 * e[0]) and v[-1] < 0.05 * v[0]
    # Sampled at 4 ms on the plant: the steering stop is never reached, and it follows the continuous loop.
    plant = SimulatedCarLikes(SECTION_6_2_START, wheelbase_m=0.1)
    y = simulate_sampled(f, plant, 0.004, 2500)
    assert plant.stop_hits.tolist() == [0, 0, 0] and np.max(np.abs(y[..., 3])) < math.pi / 2 - 0.05
    assert np.max(np.abs(y[-1, :, :2] - x[-1, :, :2])) < 1e-3


@st.composite
def random_formations(draw: st.DrawFn) -> tuple[CarLikeFormation, np.ndarray]:
    n = draw(st.integers(2, 4))
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    chosen = draw(st.lists(st.sampled_from(pairs), min_size=1, unique=True))
    adj = np.zeros((n, n), dtype=bool)
    cp = np.zeros((n, n))
    gain = st.floats(0.3, 4.0)
    for i, j in chosen:
        adj[i, j] = adj[j, i] = True
        cp[i, j] = cp[j, i] = draw(gain)
    vec = lambda lo, hi: np.array([draw(st.floats(lo, hi)) for _ in range(n)])  # noqa: E731
    shape = SinusoidalShape(
        offsets_m=np.column_stack((vec(-0.5, 0.5), vec(-0.5, 0.5))).tolist(),
        amplitudes_m=[(0.0, 0.1)] * n,
        frequency_rad_s=draw(st.floats(0.1, 0.5)),
    )
    f = CarLikeFormation(
        trajectory=Circle(centre=(0.0, 0.0), radius_m=1.5, rate_rad_s=draw(st.sampled_from([0.2, -0.3]))),
        shape=shape,
        wheelbase_m=draw(st.floats(0.1, 0.5)),
        c_e=vec(0.3, 4.0),
        c_theta=vec(0.3, 4.0),
        c_z=vec(0.3, 4.0),
        c_pair=cp,
        chi=Saturation(kind=draw(st.sampled_from(["atan", "tanh"])), bound=draw(st.floats(0.01, 0.09))),
    )
    t0 = draw(st.floats(0.0, 10.0))
    x0 = f.on_desired(t0) + np.column_stack((vec(-0.5, 0.5), vec(-0.5, 0.5), vec(-1.0, 1.0), vec(-0.8, 0.8)))
    x0[:, 3] = np.clip(x0[:, 3], -1.4, 1.4)
    return f, np.concatenate(([t0], x0.ravel()))


@settings(max_examples=40, deadline=None)
@given(random_formations())
def test_lyapunov_rate_is_the_theorems_at_any_state(case: tuple[CarLikeFormation, np.ndarray]) -> None:
    """d/dt [(5.17) + sum z_i^2] along the closed loop equals -2 sum (c^theta th_e^2 + c^z z^2 + eta chi(eta))."""
    f, packed = case
    t, x = packed[0], packed[1:].reshape(f.size, 4)
    adjacency = f.c_pair > 0
    assert (
        check_formation(
            f.trajectory, f.shape, f.wheelbase_m, f.c_e, f.c_theta, f.c_z, f.c_pair, adjacency, f.chi, 20.0, x[:, 3]
        )
        == []
    )  # every case is inside Theorem 5.2.1
    h = 1e-6
    r = f.rate(t, x)
    numeric = (f.lyapunov(t + h, x + h * r) - f.lyapunov(t - h, x - h * r)) / (2 * h)
    analytic = f.lyapunov_rate(t, x)
    assert analytic <= 0
    assert numeric == pytest.approx(analytic, rel=1e-6, abs=1e-7)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_formations())
def test_v_non_increasing_on_fixed_graphs(case: tuple[CarLikeFormation, np.ndarray]) -> None:
    """V of the closed loop (DOP853, rtol 1e-10) never increases over 4 s, for random gains, graphs and states."""
    f, packed = case
    t0 = packed[0]
    t = t0 + np.linspace(0.0, 4.0, 201)
    x = simulate_continuous(f, packed[1:].reshape(f.size, 4), t, rtol=1e-10, atol=1e-12)
    inp = [f.inputs(tk, xk) for tk, xk in zip(t, x, strict=True)]
    # The proof takes theta_i^e in R; swarm wraps it (docs/theory.md §2.2), so z jumps where it crosses pi.
    assume(max(float(np.max(np.abs(i.theta_e))) for i in inp) < 3.0)
    v = np.array([f.lyapunov(tk, xk) for tk, xk in zip(t, x, strict=True)])
    assert np.all(np.diff(v) <= 1e-8 * (1 + v[:-1])), f"V rose by {np.max(np.diff(v)):.3g}"
    assert v[-1] < v[0] or v[0] < 1e-12  # (hypothesis finds the all-on-reference start too)
    assert np.max(np.abs(x[..., 3])) < math.pi / 2


def test_pure_coordination_creates_the_shape_without_tracking() -> None:
    """Corollary 5.2.2: c_i^e = 0 on a connected chain; the world-frame errors reach consensus, not zero."""
    n = 3
    adj = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], dtype=bool)
    f = CarLikeFormation(
        CIRCLE,
        ConstantShape(offsets_m=[(0.0, 0.3), (0.3, -0.2), (-0.3, -0.2)]),
        0.2,
        np.zeros(n),
        np.ones(n),
        np.full(n, 2.0),
        3.0 * adj,
        Saturation(kind="tanh", bound=0.1),
    )
    assert (
        check_formation(
            f.trajectory, f.shape, 0.2, f.c_e, f.c_theta, f.c_z, f.c_pair, adj, f.chi, 30.0, np.zeros(n), pure=True
        )
        == []
    )
    x0 = f.on_desired(0.0) + np.array([[0.2, -0.1, 0.3, 0.0], [-0.2, 0.1, -0.2, 0.0], [0.1, 0.25, 0.1, 0.0]])
    t = np.linspace(0.0, 30.0, 31)
    x = simulate_continuous(f, x0, t, rtol=1e-9, atol=1e-11)
    e = f.desired(t).p - x[..., :2]
    spread = np.max(np.abs(e - e.mean(axis=1, keepdims=True)), axis=(1, 2))
    assert spread[-1] < 0.03 * spread[0]
    assert np.linalg.norm(e[-1].mean(axis=0)) > 0.05  # the formation is translated, not on its reference


# --- the conditions -----------------------------------------------------------------------------


def test_conditions_refuse_bad_references_and_gains_with_numbers() -> None:
    adj = ~np.eye(3, dtype=bool)
    ok = np.ones(3)
    assert check_wheelbase(0.1) is None
    assert "robots 1 have l = [-0.1] m" in (check_wheelbase(-0.1) or "")
    msg = check_positive_gains([30, 0, 30], ok, [44, 44, -1], 30 * adj, adj)
    assert msg is not None and "c_z must be > 0" in msg and "robots 3 have [-1.0]" in msg
    assert "c_e must be > 0 (Thm 5.2.1); robots 2 have [0.0]" in msg
    holes = adj * np.array([[1.0, 1, 0], [1, 1, 1], [0, 1, 1]])
    assert "c_13 = 0, c_31 = 0" in (check_positive_gains(ok, ok, ok, holes, adj) or "")
    assert "pure coordination" in (check_positive_gains(ok, ok, ok, adj * 1.0, adj, pure=True) or "")
    table = np.array([[0, 91.0, 0], [85.0, 0, 77], [0, 77, 0]])
    assert "c_12 = 91 but c_21 = 85" in (check_symmetric_gains(table, table > 0) or "")
    assert "not mutual" in (check_symmetric_gains(table, np.triu(table > 0)) or "")
    # Section 6.2's chi = (2/pi) atan (sup 1 m/s) on (3.56): v^d drops to 0.0249 m/s.
    ext = reference_extremes(TRAJ_3_56, TRIANGLE, 0.1, 60.0)
    msg = check_chi(Saturation(kind="atan", bound=1.0), ext)
    assert msg is not None and "sup|chi| = 1 m/s" in msg and "min v_i^d = 0.02485 m/s" in msg and "robot 3" in msg
    assert "continuously differentiable" in (check_chi(Saturation(kind="clip", bound=0.01), ext) or "")
    assert check_chi(Saturation(kind="atan", bound=0.02), ext) is None
    # Sections 6.3 / 6.4 start at phi(0) = pi/2.
    assert "robots 1, 2 start at phi = [1.5707963" in (check_initial_steering([math.pi / 2, -math.pi / 2, 0.0]) or "")
    # A reference that stops (v^d -> 0: phi^d -> pi/2) and one with curvature jumps.
    slow = Circle(centre=(0.0, 0.0), radius_m=0.2, rate_rad_s=0.2)  # robot 2 circles 2 mm from the centre
    ext_slow = reference_extremes(slow, ConstantShape(offsets_m=[(0.1, 0.0), (0.0, 0.198)]), 0.1, 10.0)
    assert "drops to 0.0004 m/s for robot 2" in (check_feedforward_speed(ext_slow) or "")
    assert "reaches 1.5508 rad for robot 2" in (check_assumption_1(ext_slow, phi_max_rad=1.5) or "")
    still = reference_extremes(slow, ConstantShape(offsets_m=[(0.0, 0.2)]), 0.1, 10.0)  # at the centre: no heading
    assert "drops to 0 m/s" in (check_feedforward_speed(still) or "") and "nan" in (check_assumption_1(still) or "")
    tight = reference_extremes(CIRCLE, ConstantShape(offsets_m=[(0.0, 1.45)]), 0.1, 10.0)  # radius 0.05 m
    msg = check_assumption_1(tight, phi_max_rad=0.6)
    assert msg is not None and "reaches 1.10715 rad for robot 1" in msg and "not below 0.6 rad" in msg
    assert check_assumption_1(tight) is None  # atan(l kappa) = atan(2) < pi/2
    stadium = [LineSegment(length_m=1.0), ArcSegment(radius_m=0.5, angle_rad=math.pi)] * 2
    track = Piecewise(start=(0.0, 0.0), speed_m_s=0.2, segments=stadium)
    msg = check_smooth_reference(track, ConstantShape(offsets_m=[(0.0, 0.0)]), 0.1, 30.0)
    assert msg is not None and "jumps by 0.1974 rad for robot 1 at t = 5 s" in msg
    assert check_smooth_reference(TRAJ_3_56, TRIANGLE, 0.1, 60.0) is None
    assert "not" in (check_connected(np.zeros((3, 3), dtype=bool)) or "")
    msg = check_speed_bound(ext, Saturation(kind="tanh", bound=0.02), 0.05)
    assert "robot 3 may need sup v^d + sup|chi| = 0.1009 m/s" in (msg or "")
    assert "robot 2's feedforward omega^d reaches 0.2905 rad/s" in (check_steering_rate_feedforward(ext, 1e-3) or "")
    chi = Saturation(kind="atan", bound=1.0)
    formation = (TRAJ_3_56, TRIANGLE, 0.1, 30 * ok, 0.5 * ok, 0 * ok, 30 * adj, adj, chi, 60.0, [0.0, 0.0, math.pi / 2])
    refused = ("carlike-positive-gains", "carlike-initial-steering", "carlike-chi")
    assert tuple(cid for cid, _ in check_formation(*formation)) == refused
    assert check_formation(*formation, allow=refused) == []
