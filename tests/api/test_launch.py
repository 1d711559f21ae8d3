"""swarm.launch and swarm.launch_async for real: processes over Zenoh, lockstep against the
discrete simulation (<= 1e-9 m), one process per robot, and from inside a running event loop."""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np
import pytest

import swarm

pytestmark = pytest.mark.process


def test_lockstep_with_a_process_per_robot_equals_the_discrete_simulation(tmp_path: Path) -> None:
    s = swarm.load_scenario("thesis-4.3.1", duration_s=1.0)
    run = swarm.launch(s, "lockstep", out=tmp_path / "ls")
    simulated = swarm.simulate(s)
    assert run.launch is not None and run.launch.returncode == 0 and run.outcome == "completed"
    assert sorted(p.name for p in (tmp_path / "ls" / "logs").glob("agent-*.log")) == [
        "agent-1.log",
        "agent-2.log",
        "agent-3.log",
    ]
    assert run.mode == "lockstep" and run.t.size == simulated.t.size and run.present is None
    assert float(np.abs(run.q[..., :2] - simulated.q[..., :2]).max()) <= 1e-9
    np.testing.assert_allclose(run.v_applied, simulated.v_applied, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(run.adjacency, simulated.adjacency)
    assert run.metrics["I_final"] == pytest.approx(simulated.metrics["I_final"], rel=1e-6)


def test_launch_async_from_inside_a_running_loop(tmp_path: Path) -> None:
    s = swarm.load_scenario("thesis-4.3.1", duration_s=0.5)
    ticks = 0

    async def ticking() -> None:
        nonlocal ticks
        while True:
            await asyncio.sleep(0.05)
            ticks += 1

    async def notebook() -> swarm.Run:
        beside = asyncio.create_task(ticking())
        try:
            return await swarm.launch_async(s, "lockstep", hosts=1, out=tmp_path / "async")
        finally:
            beside.cancel()

    run = asyncio.run(notebook())
    assert ticks > 0  # the loop ran while the launch went on
    assert run.outcome == "completed" and run.path == tmp_path / "async"
    assert float(np.abs(run.q - swarm.simulate(s).q).max()) <= 1e-9
