"""Lockstep runs over real Zenoh equal the centralised discrete simulation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from swarm.scenario import load_scenario
from swarm.sim import simulate

from .harness import run_swarm, trajectory_arrays


def lockstep_vs_discrete(tmp_path: Path, name: str, duration: float) -> tuple[float, dict]:
    out = tmp_path / name
    proc = run_swarm("launch", name, "--mode", "lockstep", "--duration", str(duration), "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    s = load_scenario(name).replace(duration_s=duration)
    sim = simulate(s)
    got = trajectory_arrays(out, s.size)
    assert got["t"].shape[0] == sim.t.size
    diff = np.hypot(got["x"] - sim.q[..., 0], got["y"] - sim.q[..., 1])
    np.testing.assert_allclose(got["v"], sim.v_applied, atol=1e-9)
    return float(diff.max()), json.loads((out / "summary.json").read_text())


def test_thesis_4_3_1_lockstep_equals_discrete_first_5_s(tmp_path: Path) -> None:
    worst, summary = lockstep_vs_discrete(tmp_path, "thesis-4.3.1", 5.0)
    assert worst <= 1e-9
    rt = summary["runtime"]
    assert rt["samples_missing"] == 0 and all(g == 0 for g in rt["sequence_gaps"].values())


@pytest.mark.parametrize(
    ("name", "law"),
    [
        ("thesis-6.2", "cascade-kinematic"),
        ("thesis-6.2-saturated", "cascade-saturated"),
        ("thesis-6.2-dynamic", "cascade-dynamic"),
        ("thesis-6.2-carlike", "carlike-backstepping"),
        ("mixed-formation", "tracking-coordination"),
    ],
)
def test_the_chapter_3_and_5_laws_in_lockstep_equal_the_discrete_simulation(
    tmp_path: Path, name: str, law: str
) -> None:
    """One process per robot over real Zenoh. (3.7), (3.38): each receiver rotates e_j by the
    sender's theta_j; (3.28): the senders' error rates on the wire, forces and torques on the
    dynamic plant; (5.19)/(5.36) and the mixed formation (unicycles and car-likes): the second
    exchange of each tick carries e_j' (swarm/core/step.py)."""
    worst, summary = lockstep_vs_discrete(tmp_path, name, 2.0)
    assert summary["law"] == law
    assert worst <= 1e-9
    assert summary["runtime"]["samples_missing"] == 0


def test_the_safety_filter_in_lockstep_equals_the_discrete_simulation(tmp_path: Path) -> None:
    """thesis-6.4-crossing in two hosts: each robot's filter senses the tick-k positions of every robot
    within its radius, heard over the bus; after the throw at 2 s it acts (from t = 3.53 s on)."""
    out = tmp_path / "crossing"
    proc = run_swarm(
        "launch", "thesis-6.4-crossing", "--mode", "lockstep", "--duration", "4", "--hosts", "2", "--out", str(out),
        "--quiet",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    s = load_scenario("thesis-6.4-crossing").replace(duration_s=4.0)
    sim = simulate(s)
    got = trajectory_arrays(out, s.size)
    assert np.max(np.hypot(got["x"] - sim.q[..., 0], got["y"] - sim.q[..., 1])) <= 1e-9
    np.testing.assert_allclose(got["v"], sim.v_applied, atol=1e-9)  # the filtered inputs
    safety = json.loads((out / "summary.json").read_text())["proximity"]["safety"]
    assert safety["active_tick_share"] > 0.05  # 0.117 in the simulator
    assert safety["samples_below_d_s"] == 0


def test_a_sensing_radius_beyond_the_cells_is_refused_in_one_line(tmp_path: Path) -> None:
    """With partitioned keys a robot hears the cells around its own only: the filter could miss a robot."""
    from swarm.scenario.demo import switching_demo

    s = switching_demo(duration_s=1.0)
    data = s.model_dump(mode="json")
    data["graph"]["cell_m"] = 2.0 * (s.graph.radius_m + s.graph.hysteresis_m)
    data["limits"] = {"v_max_m_s": 2.0, "omega_max_rad_s": 20.0}
    data["safety"] = {"safety_distance_m": 0.05, "sensing_radius_m": 3.0 * data["graph"]["cell_m"]}
    path = tmp_path / "sensing.json"
    path.write_text(json.dumps(data))
    proc = run_swarm("launch", str(path), "--mode", "lockstep", "--duration", "1", "--out", str(tmp_path / "o"))
    said = proc.stderr + proc.stdout
    assert proc.returncode == 2, said
    assert "sensing radius" in said and "cell_m" in said, said


@pytest.mark.slow
def test_thesis_6_4_lockstep_equals_discrete_12_processes(tmp_path: Path) -> None:
    worst, _ = lockstep_vs_discrete(tmp_path, "thesis-6.4", 1.0)
    assert worst <= 1e-9


def test_range_graph_switches_symmetrically_and_converges(tmp_path: Path) -> None:
    """The switching demo in lockstep: edges come and go, every edge mutual at every tick, errors shrink."""
    out = tmp_path / "demo"
    proc = run_swarm("launch", "--mode", "lockstep", "--duration", "40", "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    events = [json.loads(x) for x in (out / "events.jsonl").read_text().splitlines()]
    added = [e for e in events if e["kind"] == "edge-added" and e["t"] > 0]
    removed = [e for e in events if e["kind"] == "edge-removed"]
    assert added and removed
    assert summary["runtime"]["asymmetric_edge_samples"] == 0
    m = summary["metrics"]
    assert m["edges_max"] > m["edges_min"]
    assert max(m["final_e_norm_m"]) < 0.05 and m["I_final"] < 0.01 * m["I_peak"]
    # And the same switching as the centralised simulator (same range rule, same history).
    from swarm.scenario.demo import switching_demo

    sim = simulate(switching_demo(duration_s=40.0))
    got = trajectory_arrays(out, 6)
    assert np.max(np.hypot(got["x"] - sim.q[..., 0], got["y"] - sim.q[..., 1])) <= 1e-9
