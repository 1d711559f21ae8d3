"""Lockstep over the in-memory bus, in one process, equals the discrete simulation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarm.results import read_trajectory_csv
from swarm.scenario import Perturbation, load_scenario
from swarm.scenario.demo import switching_demo
from swarm.sim import simulate

from .formation_in_memory import run_in_memory, trajectory


def worst_difference(tmp_path: Path, scenario, hosts=None) -> float:  # type: ignore[no-untyped-def]
    summary, _ = run_in_memory(scenario, tmp_path, "lockstep", hosts)
    assert summary["runtime"]["stopped"] == "completed"
    sim = simulate(scenario)
    got = trajectory(tmp_path, scenario.size)
    assert got["t"].shape[0] == sim.t.size
    np.testing.assert_allclose(got["v"], sim.v_applied, atol=1e-9)
    return float(np.max(np.hypot(got["x"] - sim.q[..., 0], got["y"] - sim.q[..., 1])))


@pytest.mark.parametrize("hosts", [None, [[1, 3], [2]]], ids=["one-robot-per-node", "two-nodes"])
def test_thesis_4_3_1_lockstep_equals_discrete(tmp_path: Path, hosts: list[list[int]] | None) -> None:
    s = load_scenario("thesis-4.3.1").replace(duration_s=0.2)
    assert worst_difference(tmp_path, s, hosts) <= 1e-9


@pytest.mark.parametrize(
    ("name", "duration", "hosts"),
    [
        ("thesis-6.2-dynamic", 0.5, [[1, 2], [3]]),
        ("thesis-6.2-carlike", 0.5, [[1], [2, 3]]),
        ("mixed-formation", 0.5, [[1, 4], [2], [3]]),
    ],
)
def test_every_chapter_s_laws_with_hosts_equal_discrete(
    tmp_path: Path, name: str, duration: float, hosts: list[list[int]]
) -> None:
    """Forces and error rates on the wire (3.28), the second exchange of e_j' (car-likes, mixed); the
    safety filter over real processes is tests/runtime/test_lockstep.py's."""
    s = load_scenario(name).replace(duration_s=duration)
    assert worst_difference(tmp_path, s, hosts) <= 1e-9


def test_switching_demo_with_a_perturbation_equals_discrete(tmp_path: Path) -> None:
    s = switching_demo(duration_s=6.0)
    s = s.replace(perturbations=[Perturbation(t_s=1.0, agent=2, dx_m=0.3, dy_m=-0.2)], dt_s=0.05)
    assert worst_difference(tmp_path, s, [[1, 2, 3], [4, 5], [6]]) <= 1e-9


def test_forged_ticks_neither_deadlock_nor_change_a_lockstep_run(tmp_path: Path) -> None:
    """Ticks without the run id, and with it but off the sequence, are refused: the run completes
    and still equals the discrete simulation."""
    import asyncio

    from swarm.runtime.protocol.keys import Keys
    from swarm.runtime.protocol.messages import Decoder, Reference, Tick, encode

    s = load_scenario("thesis-4.3.1").replace(duration_s=0.2)
    keys = Keys(s.formation)

    async def attack(bus, sup) -> None:  # type: ignore[no-untyped-def]
        while sup.t0 is None:
            await asyncio.sleep(0.001)
        run = ""
        for r in await bus.request(keys.reference):
            run = Decoder(Reference).decode(r.payload).run
        for k in range(0, 200, 7):
            bus.put(keys.tick, encode(Tick(k=k, t=k * s.dt_s)))  # no run id
            bus.put(keys.tick, encode(Tick(k=k + 50, t=(k + 50) * s.dt_s, run=run)))  # ahead of the sequence
            await asyncio.sleep(0)

    summary, nodes = run_in_memory(s, tmp_path, "lockstep", attack=attack)
    assert summary["runtime"]["stopped"] == "completed"
    drops: dict[str, int] = {}
    for node in nodes:
        for reason, n in node.inbound.dropped.items():
            drops[reason] = drops.get(reason, 0) + n
    assert drops.get("foreign_run", 0) > 0 and drops.get("unexpected_tick", 0) > 0, drops
    sim = simulate(s)
    got = trajectory(tmp_path, s.size)
    assert float(np.max(np.hypot(got["x"] - sim.q[..., 0], got["y"] - sim.q[..., 1]))) <= 1e-9


def test_a_mixed_formation_runs_in_realtime_on_the_latest_e_rates_heard(tmp_path: Path) -> None:
    """Realtime has one exchange: the car-likes steer on the e_j' of their neighbours' latest states
    (published with every state); the formation still closes in on its shape."""
    s = load_scenario("mixed-formation").replace(duration_s=3.0)
    summary, nodes = run_in_memory(s, tmp_path, "realtime", [[1, 2], [3, 4]])
    assert summary["runtime"]["stopped"] == "completed"
    for node in nodes:  # each robot's e_i' of its last tick, published with its state
        assert (
            node.robots is not None
            and node.robots.fleet.last.e_rate is not None
            and np.all(node.robots.fleet.last.e_rate != 0)
        )
    m = summary["metrics"]
    assert m["I_final"] < 0.5 * m["I_peak"], m
    cols = read_trajectory_csv(tmp_path / "trajectory.csv")  # realtime under load may miss samples
    assert np.all(np.isfinite(cols["x"])) and cols["t"].max() > 2.5
