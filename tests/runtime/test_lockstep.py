"""Lockstep over real processes and Zenoh equals the centralised discrete simulation: the one
lockstep run whose messages cross process boundaries. Law by law, with hosts and single-robot
nodes, over the in-memory bus: tests/runtime/unit/test_lockstep_equals_discrete.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarm.scenario import load_scenario
from swarm.sim import simulate

from .harness import PY, Formation, trajectory_arrays

pytestmark = pytest.mark.process


def test_a_host_and_single_robot_processes_in_lockstep_equal_the_discrete_simulation(tmp_path: Path) -> None:
    """The mixed formation (unicycles and car-likes: two exchanges a tick, the second carrying e_j',
    (5.19)/(5.36)) split over a host process (robots 1, 2) and two single-robot processes."""
    duration = 2.0
    f = Formation(tmp_path, "mixed-formation", "lockstep", duration=duration)
    try:
        common = ["mixed-formation", "--connect", f.endpoint, "--formation", f.formation]
        f.start("host", [PY, "-m", "agents.host", *common, "--agents", "1,2"])
        for i in (3, 4):
            f.start_agent(i)
        assert f.wait_supervisor(300) == 0, f.log("supervisor")
        for name in ("host", "agent-3", "agent-4"):
            assert f.procs[name].wait(30) == 0, f.log(name)
    finally:
        f.stop()
    s = load_scenario("mixed-formation").replace(duration_s=duration)
    sim = simulate(s)
    got = trajectory_arrays(f.out, s.size)
    assert got["t"].shape[0] == sim.t.size
    assert np.max(np.hypot(got["x"] - sim.q[..., 0], got["y"] - sim.q[..., 1])) <= 1e-9
    np.testing.assert_allclose(got["v"], sim.v_applied, atol=1e-9)
    summary = f.summary()
    assert summary["law"] == "tracking-coordination" and summary["runtime"]["samples_missing"] == 0
