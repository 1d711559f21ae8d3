import math

import numpy as np
import pytest

from swarm.core.reference import desired_states
from swarm.scenario import Scenario
from swarm.sim import simulate

from .helpers import scenario

TRAJECTORIES = {
    "circle": {"kind": "circle", "centre": [3.5, 0.5], "radius_m": 3.0, "rate_rad_s": -0.13, "phase_rad": math.pi},
    "line": {"kind": "line", "start": [0.5, 0.5], "velocity_m_s": [0.4, 0.1]},
    "sinusoid": {
        "kind": "sinusoid",
        "start": [-1.2, -0.7],
        "velocity_m_s": [0.05, 0.025],
        "amplitude_m": 0.1,
        "frequency_rad_s": 0.3,
        "phase_rad": math.pi / 2,
    },
    "piecewise": {
        "kind": "piecewise",
        "start": [0.0, 0.0],
        "heading_rad": 0.0,
        "speed_m_s": 0.3,
        "segments": [
            {"kind": "line", "length_m": 2.0},
            {"kind": "arc", "radius_m": 0.5, "angle_rad": math.pi / 2},
            {"kind": "line", "length_m": 1.0},
            {"kind": "arc", "radius_m": 0.5, "angle_rad": math.pi / 2},
            {"kind": "line", "length_m": 2.0},
            {"kind": "arc", "radius_m": 0.5, "angle_rad": math.pi / 2},
            {"kind": "line", "length_m": 1.0},
            {"kind": "arc", "radius_m": 0.5, "angle_rad": math.pi / 2},
        ],
    },
}
SHAPES = {
    "constant": {"kind": "constant", "offsets_m": [[0.0, 0.2], [0.15, -0.1], [-0.15, -0.1]]},
    "sinusoidal": {
        "kind": "sinusoidal",
        "offsets_m": [[0.0, -0.3], [0.0, 0.0], [0.0, 0.3]],
        "amplitudes_m": [[0.0, -0.1], [0.05, 0.0], [0.0, 0.1]],
        "frequency_rad_s": [0.25, 0.2, 0.25],
    },
}


def feedforward_only(traj: dict, shape: dict, dt: float, duration: float) -> Scenario:
    base = scenario(
        reference={"trajectory": traj, "shape": shape},
        gains={"c_e": [0, 0], "c_theta": 0.0},
        graph={"kind": "none"},
        dt_s=dt,
        duration_s=duration,
    )
    d = desired_states(base.reference.trajectory, base.reference.shape, np.array([0.0]))
    robots = [{"id": i + 1, "initial": [*d.p[0, i], d.theta[0, i]]} for i in range(3)]
    return base.replace(robots=robots)


#: Where omega_vc^d jumps (piecewise paths) an offset with l_x != 0, or a moving one, makes the desired
#: heading jump too, which no unicycle can follow: there the shape is kept lateral and constant.
LATERAL = {"kind": "constant", "offsets_m": [[0.0, 0.2], [0.0, 0.0], [0.0, -0.25]]}
CASES = [(t, s) for t in TRAJECTORIES for s in SHAPES if t != "piecewise"] + [("piecewise", "lateral")]


@pytest.mark.parametrize("traj,shape", CASES)
def test_feedforward_keeps_robots_on_their_desired_states(traj: str, shape: str) -> None:
    """Every feedback gain zero, robots started on q^d(0): they stay on it (continuous mode). 32 s
    hold a whole period of every sinusoid here (the slowest, the shape's 0.2 rad/s: 31.4 s) and the
    whole piecewise loop (30.5 s: every segment and breakpoint); a wrong feedforward term drifts
    from the first second on, at its own size, far above 1e-9 m."""
    s = feedforward_only(TRAJECTORIES[traj], SHAPES.get(shape, LATERAL), dt=0.01, duration=32.0)
    run = simulate(s, "continuous")
    assert np.max(np.linalg.norm(run.e, axis=-1)) < 1e-9


@pytest.mark.parametrize("traj", ["circle", "line"])
def test_feedforward_is_exact_in_discrete_mode_for_constant_inputs(traj: str) -> None:
    """With v^d, omega^d constant the zero-order hold is exact, so discrete mode stays on too."""
    s = feedforward_only(TRAJECTORIES[traj], SHAPES["constant"], dt=0.01, duration=60.0)
    run = simulate(s, "discrete")
    assert np.max(np.linalg.norm(run.e, axis=-1)) < 1e-9


def test_desired_velocities_match_finite_differences() -> None:
    """(3.4) evaluated analytically agrees with differentiating p^d numerically."""
    for traj in TRAJECTORIES.values():
        for shape in SHAPES.values():
            s = scenario(reference={"trajectory": traj, "shape": shape})
            t = np.array([1.3, 7.1])
            h = 1e-5
            d = desired_states(s.reference.trajectory, s.reference.shape, t)
            dp = (
                desired_states(s.reference.trajectory, s.reference.shape, t + h).p
                - desired_states(s.reference.trajectory, s.reference.shape, t - h).p
            ) / (2 * h)
            np.testing.assert_allclose(np.linalg.norm(dp, axis=-1), np.abs(d.v), rtol=1e-6, atol=1e-9)
            th_plus = desired_states(s.reference.trajectory, s.reference.shape, t + h).theta
            th_minus = desired_states(s.reference.trajectory, s.reference.shape, t - h).theta
            dth = np.angle(np.exp(1j * (th_plus - th_minus))) / (2 * h)
            np.testing.assert_allclose(dth, d.omega, rtol=1e-5, atol=1e-7)


def test_circle_heading_is_the_tangent() -> None:
    """(4.66): the printed path runs clockwise, heading pi/2 - 0.13 t."""
    s = scenario(
        reference={"trajectory": TRAJECTORIES["circle"], "shape": {"kind": "constant", "offsets_m": [[0, 0]] * 3}}
    )
    t = np.array([0.0, 5.0])
    d = desired_states(s.reference.trajectory, s.reference.shape, t)
    np.testing.assert_allclose(d.p[0, 0], [0.5, 0.5], atol=1e-12)
    np.testing.assert_allclose(np.cos(d.theta[:, 0] - (np.pi / 2 - 0.13 * t)), 1.0, atol=1e-12)
    np.testing.assert_allclose(d.omega[:, 0], -0.13, atol=1e-12)
    np.testing.assert_allclose(d.v[:, 0], 0.39, atol=1e-12)


def test_reversible_heading_is_continuous_where_forward_jumps() -> None:
    """Section 6.4: desired points that reverse flip theta^d by pi in forward mode, not in reversible."""
    from swarm.scenario import load_scenario

    s = load_scenario("thesis-6.4")
    t = np.linspace(0, 12, 12001)
    jumps = {}
    for mode in ("forward", "reversible"):
        d = desired_states(s.reference.trajectory, s.reference.shape, t, mode)  # type: ignore[arg-type]
        step = np.abs(np.angle(np.exp(1j * np.diff(d.theta, axis=0))))
        jumps[mode] = step.max()
    assert jumps["forward"] > 3.0
    assert jumps["reversible"] < 0.01


def test_piecewise_loop_must_close() -> None:
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="loop = true but the segments end"):
        scenario(
            reference={
                "trajectory": {
                    "kind": "piecewise",
                    "start": [0, 0],
                    "speed_m_s": 1,
                    "segments": [{"kind": "line", "length_m": 1}],
                },
                "shape": SHAPES["constant"],
            }
        )
