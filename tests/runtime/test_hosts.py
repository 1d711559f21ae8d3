"""Several agents per process: a formation split over two hosts and three single-agent processes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swarm.scenario import load_scenario
from swarm.sim import simulate

from .harness import PY, Formation, trajectory_arrays


def test_hosts_and_single_agents_equal_the_discrete_simulation(tmp_path: Path) -> None:
    duration = 0.5
    f = Formation(tmp_path, "thesis-6.4", "lockstep", duration=duration)
    try:
        common = ["thesis-6.4", "--connect", f.endpoint, "--formation", f.formation]
        f.start("host-a", [PY, "-m", "agents.host", *common, "--agents", "1-5"])
        f.start("host-b", [PY, "-m", "agents.host", *common, "--agents", "6-9"])
        for i in (10, 11, 12):
            f.start_agent(i)
        assert f.wait_supervisor(300) == 0, f.log("supervisor")
        for name in ("host-a", "host-b", "agent-10"):
            assert f.procs[name].wait(30) == 0, f.log(name)
    finally:
        f.stop()
    s = load_scenario("thesis-6.4").replace(duration_s=duration)
    sim = simulate(s)
    got = trajectory_arrays(f.out, s.size)
    assert got["t"].shape[0] == sim.t.size
    assert np.max(np.hypot(got["x"] - sim.q[..., 0], got["y"] - sim.q[..., 1])) <= 1e-9


def test_host_rejects_bad_agent_lists(tmp_path: Path) -> None:
    import subprocess

    for spec, message in (("3-1", "must be ids and ranges"), ("1,1", "names a robot twice"), ("0-2", "outside")):
        p = subprocess.run(
            [PY, "-m", "agents.host", "thesis-4.3.1", "--agents", spec], capture_output=True, text=True, timeout=60
        )
        assert p.returncode == 2 and message in p.stderr, (spec, p.stderr)
