"""Plug-ins in the runtime, over the in-memory bus: a plug-in law and a plug-in plant in lockstep
equal the discrete simulation (one node per robot and hosts); a law that raises at t = 5 s in
realtime (VirtualClock) halts its robot, a "law_failed" event is recorded, the others complete
their mission, the outcome is degraded. The simulator halts the robot the same way."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import swarm
from swarm.runtime.clock import VirtualClock
from swarm.sim import simulate

from ..runtime.unit.formation_in_memory import run_in_memory, trajectory

SAMPLE = "tests.plugins.sample_plugins"
BASE = swarm.load_scenario("thesis-4.4", duration_s=8.0)
FLAKY = swarm.load_scenario(BASE, law={"name": f"{SAMPLE}:Flaky", "k": 2.0, "fail_at_s": 5.0, "robots": [2]})
POINTS = swarm.load_scenario(
    BASE, law={"name": f"{SAMPLE}:PointLaw"}, plant={"kind": f"{SAMPLE}:Point"}, limits={}, duration_s=2.0
)


def events(out: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]


def test_a_plug_in_law_and_plant_in_lockstep_equal_the_discrete_simulation(tmp_path: Path) -> None:
    law = swarm.load_scenario(BASE, law={"name": f"{SAMPLE}:Follow", "k": 2.0, "k_c": 0.1}, duration_s=2.0)
    for s, hosts in ((law, None), (law, [[1, 3], [2, 4]]), (POINTS, None)):
        ref = simulate(s)
        out = tmp_path / f"{s.law.name.split(':')[-1]}-{bool(hosts)}"
        summary, _ = run_in_memory(s, out, "lockstep", hosts)
        assert summary["runtime"]["stopped"] == "completed", summary["runtime"]
        cols = trajectory(out, s.size)
        for k, name in enumerate(("x", "y")):
            assert np.max(np.abs(cols[name] - ref.q[..., k])) <= 1e-9, (s.law.name, hosts, name)
        assert np.max(np.abs(ref.e[-1])) < np.max(np.abs(ref.e[0]))  # it does something


def test_the_simulator_halts_the_robot_whose_law_fails_and_records_it() -> None:
    run = simulate(FLAKY)
    failed = [ev for ev in run.events if ev["kind"] == "law_failed"]
    assert failed == [
        {
            "t": 5.0,
            "kind": "law_failed",
            "agents": [2],
            "law": f"{SAMPLE}:Flaky",
            "reason": "RuntimeError: sensor of robot(s) [2] gone",
        }
    ]
    k = round(5.0 / FLAKY.dt_s)
    assert np.all(run.v[k:, 1] == 0) and np.all(run.omega[k:, 1] == 0) and np.all(run.q[k:, 1] == run.q[k, 1])
    others = [0, 2, 3]
    assert np.all(np.abs(run.v[k:, others]) > 0)  # the others go on
    assert np.array_equal(
        run.q[: k + 1],
        simulate(swarm.load_scenario(FLAKY, law={**FLAKY.law.model_dump(), "fail_at_s": 99.0})).q[: k + 1],
    )


def test_a_law_that_raises_at_5_s_in_realtime_halts_its_robot_and_the_run_is_degraded(tmp_path: Path) -> None:
    clock = VirtualClock()
    summary, _ = run_in_memory(FLAKY, tmp_path, "realtime", [[1, 2], [3], [4]], clock=clock)
    rt = summary["runtime"]
    assert rt["stopped"] == "degraded", rt
    assert [(x["agent"], x.get("law_failed")) for x in rt["lost"]] == [(2, True)], rt["lost"]
    assert 5.0 <= rt["lost"][0]["left_t"] < 5.2, rt["lost"]
    failed = [ev for ev in events(tmp_path) if ev["kind"] == "law_failed"]
    assert (
        len(failed) == 1
        and failed[0]["agents"] == [2]
        and "RuntimeError: sensor of robot(s) [2] gone" in str(failed[0])
    )
    cols = trajectory(tmp_path, FLAKY.size)
    t = cols["t"][:, 0]
    assert t[-1] >= FLAKY.duration_s - 0.05  # the mission ran to its end
    after = t >= 5.2
    assert np.all(cols["v"][after, 1] == 0) and np.ptp(cols["x"][after, 1]) == 0  # robot 2 stands
    for b in (0, 2, 3):  # the others go on, and still track
        assert np.all(np.abs(cols["v"][after, b]) > 0), b
    assert swarm.load_run(tmp_path).outcome == "degraded"
