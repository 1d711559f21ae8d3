"""The Chapter 3 laws (3.7), (3.28), (3.38) and the dynamic unicycle (3.21).

Feedforward exactness, the chapter's Lyapunov functions on fixed graphs in continuous time (RK4
oracle, swarm.core.laws.chapter3.closed_loop), the saturated law's bounds (3.52)/(3.53), the
theorems' condition checks, and the dynamic plant against a closed form in Fresnel integrals.
"""

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.special import fresnel

from swarm.core.dynamic_plant import DynamicUnicycles, RigidBodies, dynamic_unicycle_step
from swarm.core.geometry import rotate
from swarm.core.laws.chapter3 import (
    CascadeGains,
    CascadeInputs,
    DynamicGains,
    DynamicInputs,
    check_dynamic_gains,
    check_feedforward,
    check_kinematic_gains,
    check_saturated,
    desired_accelerations,
    dynamic_cascade,
    error_rates,
    kinematic_cascade,
    nominal_velocity_rates,
    robot_frame_errors,
    saturated_cascade,
    saturated_input_bounds,
)
from swarm.core.laws.chapter3.closed_loop import (
    Chapter3Law,
    ClosedLoopRun,
    FixedFormation,
    desired_start,
    simulate_closed_loop,
)
from swarm.core.laws.chapter3.lyapunov import (
    dynamic_heading_lyapunov,
    dynamic_tracking_lyapunov,
    heading_lyapunov,
    kinematic_tracking_lyapunov,
    saturated_tracking_lyapunov,
)
from swarm.core.laws.saturation import Saturation
from swarm.core.plant import unicycle_step
from swarm.core.reference import Circle, ConstantShape, Line, Sinusoid, SinusoidalShape, desired_states

S3 = math.sqrt(3.0)
#: (3.56)-(3.57) with the 0.3 m triangle of Section 3.4.
THESIS_356 = Sinusoid(
    start=(-1.2, -0.7), velocity_m_s=(0.05, 0.025), amplitude_m=0.1, frequency_rad_s=0.3, phase_rad=math.pi / 2
)
TRIANGLE = ConstantShape(offsets_m=[(-0.15, -0.15 / S3), (0.15, -0.15 / S3), (0.0, 0.3 / S3)])
CIRCLE = Circle(centre=(0.0, 0.0), radius_m=1.5, rate_rad_s=0.3)
#: A wavy path whose omega^d changes fast (|omega^d'| ~ 1 rad/s^2), radius of curvature >= 0.4 m.
WAVE = Sinusoid(start=(0.0, 0.0), velocity_m_s=(0.5, 0.0), amplitude_m=0.3, frequency_rad_s=1.0)


def table_3_1(connected: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Table 3.1's gains: c (3, 3) and c_pair (3, 3, 3); disconnected sets c~_23 = c~_32 = 0."""
    c = np.array([[6.0, 4.0, 0.1], [6.0, 1.5, 0.3], [2.0, 3.0, 0.5]])
    p = np.zeros((3, 3, 3))
    p[0, 1] = p[1, 0] = (19.0, 15.0, 3.0)
    if connected:
        p[1, 2] = p[2, 1] = (27.0, 15.0, 3.0)
    return c, p


def triangle_formation(**law: object) -> FixedFormation:
    n = 3
    return FixedFormation(THESIS_356, TRIANGLE, np.zeros((n, 3)), np.zeros((n, n, 3)), **law)  # type: ignore[arg-type]


def start_from_errors(f: FixedFormation, error: np.ndarray) -> np.ndarray:
    """Poses (N, 3) whose robot-frame errors (3.5) at t = 0 are `error`."""
    d = desired_start(f)
    theta = d[:, 2] - error[:, 2]
    return np.column_stack((d[:, :2] - rotate(theta, error[:, :2]), theta))


# --- the reference accelerations (3.28) needs -------------------------------------------------


@pytest.mark.parametrize(
    ("trajectory", "shape"),
    [
        (THESIS_356, TRIANGLE),
        (CIRCLE, TRIANGLE),
        (
            THESIS_356,
            SinusoidalShape(
                offsets_m=[(0, -0.5), (0, 0), (0, 0.5)],
                amplitudes_m=[(0, -0.2), (0, 0), (0, 0.2)],
                frequency_rad_s=0.25,
            ),
        ),
    ],
)
def test_desired_accelerations_are_the_rates_of_the_desired_velocities(trajectory, shape) -> None:
    t, h = np.linspace(0.5, 40.0, 41), 3e-4
    dv, dw = desired_accelerations(trajectory, shape, t)
    s = [desired_states(trajectory, shape, t + k * h) for k in (-2, -1, 1, 2)]
    fd_v = (s[0].v - 8 * s[1].v + 8 * s[2].v - s[3].v) / (12 * h)
    fd_w = (s[0].omega - 8 * s[1].omega + 8 * s[2].omega - s[3].omega) / (12 * h)
    assert np.max(np.abs(dv - fd_v)) < 1e-9
    assert np.max(np.abs(dw - fd_w)) < 1e-9


def test_error_rates_are_the_derivative_of_the_robot_frame_errors() -> None:
    rng = np.random.default_rng(3)
    q = np.column_stack((rng.uniform(-1, 1, (3, 2)), rng.uniform(-3, 3, 3)))
    v, w, t, h = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3), 7.0, 1e-5

    def err(dt: float) -> np.ndarray:
        d = desired_states(THESIS_356, TRIANGLE, np.array([t + dt]))
        return robot_frame_errors(unicycle_step(q, v, w, dt), d.p[0], d.theta[0])

    d = desired_states(THESIS_356, TRIANGLE, np.array([t]))
    rate = error_rates(err(0.0), v, w, d.v[0], d.omega[0])
    assert np.max(np.abs((err(h) - err(-h)) / (2 * h) - rate)) < 1e-8


def test_nominal_velocity_rates_are_the_derivative_of_3_22() -> None:
    """(3.28) differentiates (3.22) in closed form; compare with differences along a (3.21) trajectory."""
    rng = np.random.default_rng(4)
    n, h, t0 = 4, 1e-3, 3.0
    shape = ConstantShape(offsets_m=[tuple(o) for o in rng.uniform(-0.2, 0.2, (n, 2))])
    c, p = rng.uniform(0.2, 3, (n, 3)), rng.uniform(0.2, 3, (n, n, 3))
    p = 0.5 * (p + p.transpose(1, 0, 2)) * (1 - np.eye(n))[..., None]
    g = CascadeGains(c, p)
    bodies = RigidBodies(rng.uniform(0.5, 2, n), rng.uniform(0.01, 0.1, n))
    force, torque = rng.uniform(-1, 1, n), rng.uniform(-0.05, 0.05, n)
    states = [np.column_stack((rng.uniform(-1, 1, (n, 2)), rng.uniform(-3, 3, n), rng.uniform(0, 1, (n, 2))))]
    for _ in range(4):
        states.append(dynamic_unicycle_step(states[-1], force, torque, bodies, h)[0])
    times = t0 + h * np.arange(-2, 3)
    d = desired_states(WAVE, shape, times)

    def inputs(k: int) -> CascadeInputs:
        err = robot_frame_errors(states[k][:, :3], d.p[k], d.theta[k])
        return CascadeInputs(err, d.v[k], d.omega[k], np.broadcast_to(err, (n, n, 3)))

    v_bar = np.array([kinematic_cascade(inputs(k), g) for k in range(5)])  # (5, 2, n)
    fd = (v_bar[0] - 8 * v_bar[1] + 8 * v_bar[3] - v_bar[4]) / (12 * h)
    x = inputs(2)
    s = states[2]
    rates = error_rates(x.error, s[:, 3], s[:, 4], x.v_d, x.omega_d)
    dv_d, dw_d = desired_accelerations(WAVE, shape, times[2:3])
    dyn = DynamicInputs(x, s[:, 3], s[:, 4], dv_d[0], dw_d[0], np.broadcast_to(rates, (n, n, 3)))
    err = np.max(np.abs(np.array(nominal_velocity_rates(dyn, g)) - fd))
    assert err < 1e-7, err


# --- feedforward exactness --------------------------------------------------------------------


@pytest.mark.parametrize(("law", "step_s"), [("kinematic", 0.02), ("saturated", 0.02), ("dynamic", 0.01)])
def test_robots_on_their_desired_states_with_zero_gains_stay_there(law: str, step_s: float) -> None:
    """(3.56): 60 s of pure feedforward ((3.28): F = m v^d', tau = J omega^d') keeps ||e|| < 1e-9 m."""
    z = np.zeros(3)
    f = triangle_formation(
        c_vx=z,
        c_vv=z,
        c_omega=z,
        bodies=RigidBodies(np.array([0.2, 0.3, 0.25]), np.array([1e-3, 2e-3, 1.5e-3])),
        alpha=Saturation(kind="tanh", bound=0.05),
        gamma=Saturation(kind="tanh", bound=0.1),
    )
    s0 = desired_start(f) if law == "dynamic" else desired_start(f)[:, :3]
    run = simulate_closed_loop(law, f, s0, 60.0, step_s)  # type: ignore[arg-type]
    assert np.max(np.linalg.norm(run.error[..., :2], axis=-1)) < 1e-9
    assert np.max(np.abs(run.error[..., 2])) < 1e-9
    if law == "dynamic":
        d = desired_states(f.trajectory, f.shape, run.t)
        assert np.max(np.abs(run.state[..., 3] - d.v)) < 1e-9
        assert np.max(np.abs(run.state[..., 4] - d.omega)) < 1e-9


# --- Lyapunov functions on fixed graphs ---------------------------------------------------------

gain = st.floats(0.2, 3.0)


@st.composite
def formations(draw: st.DrawFn) -> FixedFormation:
    """2-4 robots, a random fixed graph with symmetric pair gains, a curved reference."""
    n = draw(st.integers(2, 4))
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    c = np.array([[draw(gain) for _ in range(3)] for _ in range(n)])
    p = np.zeros((n, n, 3))
    for i, j in draw(st.lists(st.sampled_from(pairs), unique=True)):
        p[i, j] = p[j, i] = [draw(gain) for _ in range(3)]
    offsets = [(draw(st.floats(-0.2, 0.2)), draw(st.floats(-0.2, 0.2))) for _ in range(n)]
    positive = st.floats(0.5, 5.0)
    sat = st.builds(Saturation, kind=st.sampled_from(["tanh", "atan", "clip"]), bound=st.floats(0.1, 2.0))
    return FixedFormation(
        draw(st.sampled_from([CIRCLE, Circle(centre=(1.0, 0.0), radius_m=1.5, rate_rad_s=-0.3), THESIS_356, WAVE])),
        ConstantShape(offsets_m=offsets),
        c,
        p,
        c_vx=np.array([draw(positive) for _ in range(n)]),
        c_vv=np.array([draw(positive) for _ in range(n)]),
        c_omega=np.array([draw(positive) for _ in range(n)]),
        bodies=RigidBodies(np.array([draw(st.floats(0.1, 2.0)) for _ in range(n)]), np.full(n, 0.01)),
        alpha=draw(sat),
        gamma=draw(sat),
    )


def random_errors(draw: st.DrawFn, n: int, position: float, heading: float) -> np.ndarray:
    return np.array(
        [
            [
                draw(st.floats(-position, position)),
                draw(st.floats(-position, position)),
                draw(st.floats(-heading, heading)),
            ]
            for _ in range(n)
        ]
    )


def assert_non_increasing(v: np.ndarray) -> None:
    rise = np.max(np.diff(v))
    assert rise <= 1e-10 * (1.0 + v[0]), f"V rose by {rise:.3g} (V(0) = {v[0]:.3g})"
    if v[0] > 1e-6:
        assert v[-1] < v[0]


DURATION_S, STEP_S = 2.0, 0.005


def assert_lyapunov_non_increasing(
    law: Chapter3Law, f: FixedFormation, e: np.ndarray, tracking_lyapunov: Callable[[np.ndarray], np.ndarray]
) -> None:
    """From errors e * (1, 1, 0) (Theta^e = 0), `tracking_lyapunov` of the errors; from e, 1/2 |Theta^e|^2."""
    tracking = simulate_closed_loop(law, f, start_from_errors(f, e * [1, 1, 0]), DURATION_S, STEP_S)
    assert_non_increasing(tracking_lyapunov(tracking.error))
    heading = simulate_closed_loop(law, f, start_from_errors(f, e), DURATION_S, STEP_S)
    assert_non_increasing(heading_lyapunov(heading.error))


@settings(max_examples=4)
@given(formations(), st.data())
def test_kinematic_law_lyapunov_functions_do_not_increase(f: FixedFormation, data: st.DataObject) -> None:
    """(3.15) while Theta^e = 0 (V' = -X^T C^x X, (3.16)), and 1/2 |Theta^e|^2 for (3.18)."""
    e = random_errors(data.draw, f.c.shape[0], 1.0, 2.5)
    assert_lyapunov_non_increasing("kinematic", f, e, lambda x: kinematic_tracking_lyapunov(x, f.c, f.c_pair))


@settings(max_examples=4)
@given(formations(), st.data())
def test_dynamic_law_lyapunov_functions_do_not_increase(f: FixedFormation, data: st.DataObject) -> None:
    """(3.31) while Theta^e = Omega^e = 0 ((3.32)), and a weighted |z_2|^2 for (3.33) (not in the thesis)."""
    n = f.c.shape[0]
    e = random_errors(data.draw, n, 1.0, 1.5)
    v_e = np.array([data.draw(st.floats(-0.5, 0.5)) for _ in range(n)])
    w_e = np.array([data.draw(st.floats(-0.5, 0.5)) for _ in range(n)])
    assert f.c_vx is not None and f.c_omega is not None

    def run_from(errors: np.ndarray, omega_e: np.ndarray) -> ClosedLoopRun:
        """Start at `errors`, v = v_bar + v_e and omega = omega_bar + omega_e (3.23)."""
        d = desired_start(f)
        x = CascadeInputs(errors, d[:, 3], d[:, 4], np.broadcast_to(errors, (n, n, 3)))
        v_bar, w_bar = kinematic_cascade(x, CascadeGains(f.c, f.c_pair))
        s0 = np.column_stack((start_from_errors(f, errors), v_bar + v_e, w_bar + omega_e))
        return simulate_closed_loop("dynamic", f, s0, DURATION_S, STEP_S)

    tracking = run_from(e * [1, 1, 0], np.zeros(n))  # z_2 = (Theta^e, Omega^e) = 0
    v_err = tracking.state[..., 3] - tracking.v_bar
    assert_non_increasing(dynamic_tracking_lyapunov(tracking.error, v_err, f.c, f.c_pair, f.c_vx))
    heading = run_from(e, w_e)
    w_err = heading.state[..., 4] - heading.omega_bar
    assert_non_increasing(dynamic_heading_lyapunov(heading.error, w_err, f.c, f.c_pair, f.c_omega))


@settings(max_examples=4)
@given(formations(), st.data())
def test_saturated_law_lyapunov_functions_do_not_increase(f: FixedFormation, data: st.DataObject) -> None:
    """1/2 (|X^e|^2 + |Y^e|^2) while Theta^e = 0 (proof of Thm 3.2.10, item 2), and 1/2 |Theta^e|^2 (3.48)."""
    e = random_errors(data.draw, f.c.shape[0], 5.0, 2.5)
    assert_lyapunov_non_increasing("saturated", f, e, saturated_tracking_lyapunov)


# --- the saturated law's bounds ---------------------------------------------------------------

B, K = 5, 4
sat = st.builds(Saturation, kind=st.sampled_from(["tanh", "atan", "clip"]), bound=st.floats(0.01, 3.0))


@given(
    arrays(float, (B, 3), elements=st.floats(-1e3, 1e3)),
    arrays(float, (B, K, 3), elements=st.floats(-1e3, 1e3)),
    arrays(float, B, elements=st.floats(-2, 2)),
    arrays(float, B, elements=st.floats(-2, 2)),
    arrays(float, (B, 3), elements=st.floats(0, 50)),
    arrays(float, (B, K, 3), elements=st.floats(0, 50)),
    sat,
    sat,
    arrays(float, B, elements=st.floats(0.1, 200)),
    arrays(float, B, elements=st.floats(0.1, 200)),
)
def test_saturated_law_never_exceeds_its_bounds(error, error_nbr, v_d, w_d, c, c_pair, alpha, gamma, v_max, w_max):
    """|v_i| <= v_i^* + alpha_bar (c^x + 2 sum c~^x) (3.52), |omega_i| likewise (3.53), for any errors;
    and where saturated_input_bounds says the limits hold, they do."""
    v, w = saturated_cascade(CascadeInputs(error, v_d, w_d, error_nbr), CascadeGains(c, c_pair), alpha, gamma)
    b = saturated_input_bounds(c, c_pair, alpha, gamma, np.abs(v_d), np.abs(w_d), v_max, w_max)
    assert np.all(np.abs(v) <= b.v_bound * (1 + 1e-12) + 1e-12)
    assert np.all(np.abs(w) <= b.omega_bound * (1 + 1e-12) + 1e-12)
    assert np.all(np.abs(v[b.v_ok]) <= v_max[b.v_ok] * (1 + 1e-12))
    assert np.all(np.abs(w[b.omega_ok]) <= w_max[b.omega_ok] * (1 + 1e-12))


# --- the theorems' conditions -----------------------------------------------------------------


def test_table_3_1_meets_theorem_3_2_1_and_broken_gains_are_refused_with_numbers() -> None:
    c, p = table_3_1()
    assert check_kinematic_gains(c, p) is None
    assert check_kinematic_gains(*table_3_1(connected=False)) is None
    asym = p.copy()
    asym[1, 0, 0] = 20.0
    msg = check_kinematic_gains(c, asym)
    assert msg is not None and "[symmetric-gains] c~_12^x = 19 but c~_21^x = 20" in msg
    theta_only = p.copy()
    theta_only[1, 0, 2] = 1.0  # Theorem 3.2.1 does not ask c~^theta to be symmetric
    assert check_kinematic_gains(c, theta_only) is None
    c_bad = c.copy()
    c_bad[1, 1] = 0.0
    msg = check_kinematic_gains(c_bad, p)
    assert msg is not None and "c_i^y must be > 0 (Theorem 3.2.1); robots 2 have [0.0]" in msg
    missing = p.copy()
    missing[0, 1, 1] = missing[1, 0, 1] = 0.0
    msg = check_kinematic_gains(c, missing)
    assert msg is not None and "c~_12^y = 0 on edge 1-2" in msg


def test_table_3_2_meets_theorem_3_2_7_and_a_zero_damping_is_refused() -> None:
    c, p = table_3_1()
    c_vv, c_vx, c_w = np.array([15.0, 15.0, 9.0]), np.array([15.0, 15.0, 9.0]), np.full(3, 15.0)
    assert check_dynamic_gains(c, p, c_vx, c_vv, c_w) is None
    msg = check_dynamic_gains(c, p, c_vx, np.array([15.0, 15.0, 0.0]), c_w)
    assert msg is not None and "c^vv must be > 0 (Theorem 3.2.7); robots 3 have [0.0]" in msg


def section_3_3_feedforward_extremes() -> tuple[np.ndarray, np.ndarray]:
    """sup |v_i^d|, sup |omega_i^d| for (3.55) (v_vc = 5, omega_vc = 0.2 sin t) and the 20 m triangle.

    In the centre's frame p_i^d' = R(theta_vc) b, b = (5 - omega l_y, omega l_x), so v_i^d = |b| and
    omega_i^d = omega + (b x b') / |b|^2 with b' = omega' (-l_y, l_x): no need to integrate the path.
    """
    l = np.array([(-10.0, -10 * S3 / 3), (10.0, -10 * S3 / 3), (0.0, 20 * S3 / 3)])
    t = np.linspace(0.0, 300.0, 300_001)[:, None]
    w, dw = 0.2 * np.sin(t), 0.2 * np.cos(t)
    bx, by, dbx, dby = 5 - w * l[:, 1], w * l[:, 0], -dw * l[:, 1], dw * l[:, 0]
    v = np.hypot(bx, by)
    return v.max(axis=0), np.abs(w + (bx * dby - by * dbx) / v**2).max(axis=0)


def test_section_3_3_3_saturated_gains_break_3_43_and_3_44_when_connected() -> None:
    """The thesis says Table 3.3 with alpha = 0.9 tanh, gamma = 0.5 tanh keeps v <= 10, omega <= 2;
    (3.43) fails for robots 2 and 3 and (3.44) for robot 2 on the connected graph."""
    v_star, w_star = section_3_3_feedforward_extremes()
    c = np.array([[0.4, 0.0, 0.7], [0.15, 0.0, 0.7], [0.3, 0.0, 0.7]])
    p = np.zeros((3, 3, 3))
    p[0, 1] = p[1, 0] = p[1, 2] = p[2, 1] = (1.5, 0.0, 0.9)
    alpha, gamma = Saturation(kind="tanh", bound=0.9), Saturation(kind="tanh", bound=0.5)
    msg = check_saturated(c, p, alpha, gamma, v_star, w_star, 10.0, 2.0)
    assert msg is not None
    assert (
        "[3.43] robot 2: v* + alpha_bar (c^x + 2 sum_j c~^x) = 6.472 + 0.9 * (0.15 + 2 * 3) = 12.01 > v_bar = 10" in msg
    )
    assert "[3.44] robot 2: omega* + gamma_bar (c^theta + 2 sum_j c~^theta) = 0.5222 + 0.5 * (0.7 + 2 * 1.8)" in msg
    assert "[3.43] robot 3" in msg and "robot 1" not in msg
    p[1, 2] = p[2, 1] = 0.0  # the disconnected graph of Figure 3.1(a) does meet them
    assert check_saturated(c, p, alpha, gamma, v_star, w_star, 10.0, 2.0) is None
    msg = check_saturated(c, p, alpha, gamma, np.full(3, 10.0), w_star, 10.0, 2.0)
    assert msg is not None and "[3.39] robot 1: v* = 10 is not below v_bar = 10" in msg
    p[0, 1, 2] = 0.5  # Theorem 3.2.10 does need c~^theta symmetric
    msg = check_saturated(c, p, alpha, gamma, v_star, w_star, 10.0, 2.0)
    assert msg is not None and "c~_12^theta = 0.5 but c~_21^theta = 0.9" in msg


def test_feedforward_needs_nonzero_speed_and_persistent_excitation() -> None:
    t = np.linspace(0.0, 120.0, 12_001)
    d = desired_states(THESIS_356, TRIANGLE, t)
    assert check_feedforward(t, d.v, d.omega, window_s=30.0) is None
    line = desired_states(Line(start=(0.0, 0.0), velocity_m_s=(0.3, 0.0)), TRIANGLE, t)
    msg = check_feedforward(t, line.v, line.omega, window_s=30.0)
    assert msg is not None and "[persistent-excitation]" in msg and "drops to 0 rad^2/s" in msg
    hub = desired_states(CIRCLE, ConstantShape(offsets_m=[(0.0, 1.5), (0.0, 0.0)]), t)  # robot 1 at the hub
    msg = check_feedforward(t, hub.v, hub.omega, window_s=30.0)
    assert msg is not None and "[feedforward-speed]" in msg and "for robots 1:" in msg


# --- the dynamic unicycle (3.21) --------------------------------------------------------------


def fresnel_position(s0: np.ndarray, a: float, alpha: float, dt: float) -> tuple[float, float]:
    """x, y after dt with v' = a, omega' = alpha != 0 held: theta = phi0 + (alpha/2) u^2, u = s + omega0/alpha,
    v = c0 + a u, so the integral is c0 times a Fresnel integral plus an elementary one."""
    x0, y0, th0, v0, w0 = s0
    k, shift = alpha / 2.0, w0 / alpha
    u0, u1 = shift, dt + shift
    c0, phi0 = v0 - a * shift, th0 - w0**2 / (2.0 * alpha)
    scale = math.sqrt(2.0 * abs(k) / math.pi)
    (s_1, c_1), (s_0, c_0) = fresnel(u1 * scale), fresnel(u0 * scale)
    j0 = math.sqrt(math.pi / (2.0 * abs(k))) * ((c_1 - c_0) + 1j * math.copysign(1.0, k) * (s_1 - s_0))
    j1 = (np.exp(1j * k * u1**2) - np.exp(1j * k * u0**2)) / (2j * k)
    z = np.exp(1j * phi0) * (c0 * j0 + a * j1)
    return x0 + z.real, y0 + z.imag


@settings(max_examples=60)
@given(
    st.lists(st.floats(-3, 3), min_size=5, max_size=5),
    st.floats(-3, 3),
    st.floats(1, 10),
    st.booleans(),
    st.sampled_from([0.01, 0.1, 0.5, 2.0]),
)
def test_dynamic_plant_is_within_its_error_bound_of_the_closed_form(s0, accel, ang_accel, left, dt) -> None:
    bodies = RigidBodies(np.array([0.7]), np.array([0.05]))
    alpha = ang_accel if left else -ang_accel
    s0 = np.asarray(s0)
    nxt, bound = dynamic_unicycle_step(s0[None], accel * 0.7, alpha * 0.05, bodies, dt)
    x, y = fresnel_position(s0, accel, alpha, dt)
    assert bound[0] <= 1e-12
    assert math.hypot(nxt[0, 0] - x, nxt[0, 1] - y) <= bound[0] + 1e-14
    assert nxt[0, 3] == pytest.approx(s0[3] + accel * dt, abs=1e-14)
    assert nxt[0, 4] == pytest.approx(s0[4] + alpha * dt, abs=1e-14)


def test_dynamic_plant_without_inputs_is_the_exact_unicycle() -> None:
    rng = np.random.default_rng(5)
    s0 = np.column_stack((rng.uniform(-2, 2, (8, 3)), rng.uniform(-1, 1, 8), rng.uniform(-4, 4, 8)))
    plant = DynamicUnicycles(s0, RigidBodies(np.ones(8), np.full(8, 0.01)), tolerance_m=1e-15)
    plant.command(np.zeros(8), np.zeros(8), 0.3)
    assert np.max(np.abs(plant.pose - unicycle_step(s0[:, :3], s0[:, 3], s0[:, 4], 0.3))) < 1e-14
    assert np.array_equal(plant.velocity, s0[:, 3:])
    assert np.all(plant.last_error_bound_m <= 1e-15)
    plant.displace(2, 0.5, -0.25)
    moved = unicycle_step(s0[2, :3], s0[2, 3], s0[2, 4], 0.3)[:2] + np.array([0.5, -0.25])
    assert plant.pose[2, :2] == pytest.approx(moved)


def test_rigid_bodies_refuse_non_positive_mass_with_the_numbers() -> None:
    with pytest.raises(ValueError, match=r"m = \[1.0, 0.0\]"):
        RigidBodies(np.array([1.0, 0.0]), np.array([0.1, 0.1]))


def test_dynamic_law_drives_the_sampled_dynamic_plant_to_its_desired_states() -> None:
    """(3.28) held over dt = 10 ms on DynamicUnicycles: the errors shrink by well over 10x in 20 s."""
    c, p = table_3_1()
    bodies = RigidBodies(np.array([0.2, 0.3, 0.25]), np.array([1e-3, 2e-3, 1.5e-3]))
    gains = DynamicGains(
        CascadeGains(c * [0.3, 3, 4], p * [0.05, 0.1, 0.3]), np.full(3, 4.0), np.full(3, 4.0), np.full(3, 6.0)
    )
    f = FixedFormation(CIRCLE, TRIANGLE, c, p)
    s0 = desired_start(f)
    s0[:, :3] = start_from_errors(f, np.array([[0.2, -0.1, 0.3], [-0.1, 0.2, -0.2], [0.1, 0.1, 0.1]]))
    plant, dt = DynamicUnicycles(s0, bodies), 0.01
    t = np.arange(2001) * dt
    d = desired_states(CIRCLE, TRIANGLE, t)
    dv_d, dw_d = desired_accelerations(CIRCLE, TRIANGLE, t)
    first = None
    for k in range(t.size):
        err = robot_frame_errors(plant.pose, d.p[k], d.theta[k])
        first = np.linalg.norm(err) if first is None else first
        v, w = plant.velocity.T
        rates = error_rates(err, v, w, d.v[k], d.omega[k])
        x = DynamicInputs(
            CascadeInputs(err, d.v[k], d.omega[k], np.broadcast_to(err, (3, 3, 3))),
            v,
            w,
            dv_d[k],
            dw_d[k],
            np.broadcast_to(rates, (3, 3, 3)),
        )
        plant.command(*dynamic_cascade(x, gains, bodies), dt)
    assert np.linalg.norm(err) < 0.05 * first
