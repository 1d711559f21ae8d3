"""Lockstep equals the centralised discrete simulation (<= 1e-9 m), law by law, over the in-memory
bus: a supervisor and agent nodes in one process, some nodes running one robot and some several
(as single-robot processes and hosts do). What only processes and Zenoh add is
tests/runtime/test_lockstep.py's."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarm.scenario import Scenario, load_scenario
from swarm.scenario.demo import switching_demo
from swarm.sim import simulate

from .formation_in_memory import run_in_memory, trajectory


def lockstep_vs_discrete(out: Path, s: Scenario, hosts: list[list[int]]) -> tuple[float, dict[str, Any]]:
    """The worst position difference of a lockstep run from the discrete simulation, and the run's
    summary; the applied inputs must agree to 1e-9 too, and no sample may be missing."""
    summary, _ = run_in_memory(s, out, "lockstep", hosts)
    assert summary["runtime"]["stopped"] == "completed", summary["runtime"]
    assert summary["runtime"]["samples_missing"] == 0
    sim = simulate(s)
    got = trajectory(out, s.size)
    assert got["t"].shape[0] == sim.t.size
    np.testing.assert_allclose(got["v"], sim.v_applied, atol=1e-9)
    return float(np.max(np.hypot(got["x"] - sim.q[..., 0], got["y"] - sim.q[..., 1]))), summary


def test_thesis_4_3_1_lockstep_equals_discrete_first_5_s(tmp_path: Path) -> None:
    """One node per robot: each robot's states arrive without a gap in their sequence numbers."""
    s = load_scenario("thesis-4.3.1").replace(duration_s=5.0)
    worst, summary = lockstep_vs_discrete(tmp_path, s, [[1], [2], [3]])
    assert worst <= 1e-9
    assert all(g == 0 for g in summary["runtime"]["sequence_gaps"].values())


@pytest.mark.parametrize(
    ("name", "law", "hosts"),
    [
        ("thesis-6.2", "cascade-kinematic", [[1], [2, 3]]),
        ("thesis-6.2-saturated", "cascade-saturated", [[1, 3], [2]]),
        ("thesis-6.2-dynamic", "cascade-dynamic", [[1], [2], [3]]),
        ("thesis-6.2-carlike", "carlike-backstepping", [[1, 2, 3]]),
        ("mixed-formation", "tracking-coordination", [[1], [2, 3], [4]]),
    ],
)
def test_the_chapter_3_and_5_laws_in_lockstep_equal_the_discrete_simulation(
    tmp_path: Path, name: str, law: str, hosts: list[list[int]]
) -> None:
    """(3.7), (3.38): each receiver rotates e_j by the sender's theta_j; (3.28): the senders' error
    rates on the wire, forces and torques on the dynamic plant; (5.19)/(5.36) and the mixed
    formation (unicycles and car-likes): the second exchange of each tick carries e_j'
    (swarm/core/step.py)."""
    s = load_scenario(name).replace(duration_s=2.0)
    worst, summary = lockstep_vs_discrete(tmp_path, s, hosts)
    assert summary["law"] == law
    assert worst <= 1e-9


def test_the_safety_filter_in_lockstep_equals_the_discrete_simulation(tmp_path: Path) -> None:
    """thesis-6.4-crossing: each robot's filter senses the tick-k positions of every robot within
    its radius, heard over the bus; after the throw at 2 s it acts (from t = 3.53 s on)."""
    s = load_scenario("thesis-6.4-crossing").replace(duration_s=4.0)
    half = s.size // 2
    worst, summary = lockstep_vs_discrete(tmp_path, s, [list(range(1, half + 1)), list(range(half + 1, s.size + 1))])
    assert worst <= 1e-9  # and the filtered inputs, to 1e-9
    safety = summary["proximity"]["safety"]
    assert safety["active_tick_share"] > 0.05  # 0.117 in the simulator
    assert safety["samples_below_d_s"] == 0


def test_thesis_6_4_in_hosts_and_single_robot_nodes_equals_discrete(tmp_path: Path) -> None:
    """Twelve robots: two nodes of five and four robots, three of one."""
    s = load_scenario("thesis-6.4").replace(duration_s=1.0)
    hosts = [[1, 2, 3, 4, 5], [6, 7, 8, 9], [10], [11], [12]]
    worst, _ = lockstep_vs_discrete(tmp_path, s, hosts)
    assert worst <= 1e-9


def test_range_graph_switches_symmetrically_and_converges(tmp_path: Path) -> None:
    """The switching demo: edges come and go, every edge mutual at every tick, errors shrink, and
    the same switching as the centralised simulator (same range rule, same history)."""
    s = switching_demo(duration_s=40.0)
    worst, summary = lockstep_vs_discrete(tmp_path, s, [[1, 2], [3], [4, 5, 6]])
    assert worst <= 1e-9
    events = [json.loads(x) for x in (tmp_path / "events.jsonl").read_text().splitlines()]
    added = [e for e in events if e["kind"] == "edge-added" and e["t"] > 0]
    removed = [e for e in events if e["kind"] == "edge-removed"]
    assert added and removed
    assert summary["runtime"]["asymmetric_edge_samples"] == 0
    m = summary["metrics"]
    assert m["edges_max"] > m["edges_min"]
    assert max(m["final_e_norm_m"]) < 0.05 and m["I_final"] < 0.01 * m["I_peak"]
