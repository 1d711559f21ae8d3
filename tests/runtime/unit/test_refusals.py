"""What a node or the launcher refuses to run, and how it says so: in this process (over the
in-memory bus where a formation is needed). A test here that started a process or opened a Zenoh
session instead of refusing fails (tests/conftest.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import agents.host
import agents.robot
from swarm.cli import main as swarm
from swarm.runtime.node.agent import AgentRefused
from swarm.scenario import load_scenario

from .formation_in_memory import run_in_memory


def test_an_agent_refuses_gains_that_are_unstable_at_its_period(tmp_path: Path) -> None:
    """thesis-4.3.1's nominal gains need dt < 5 ms: at 50 Hz the agent itself refuses to start, on
    the supervisor's reference, naming its own bound."""
    s = load_scenario("thesis-4.3.1").replace(duration_s=2.0)
    with pytest.raises(AgentRefused, match="unstable at a 20 ms period") as refused:
        run_in_memory(s, tmp_path, "realtime", [[1]])
    assert "this robot's own bound" in str(refused.value)


def test_a_refused_agent_process_exits_3_and_says_why(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """`swarm agent` as its process runs it, on a session that is not opened, its robots refused."""

    class NoSession:
        def __init__(self, config: object) -> None: ...

        def __enter__(self) -> NoSession:
            return self

        def __exit__(self, *exc: object) -> None: ...

    async def refused(*args: object, **kwargs: object) -> None:
        raise AgentRefused("unstable at a 20 ms period")

    monkeypatch.setattr("swarm.runtime.bus.zenoh_bus.ZenohBus", NoSession)
    monkeypatch.setattr("swarm.runtime.node.agent.run_agents", refused)
    assert agents.robot.main(["thesis-4.3.1", "--id", "1"]) == 3
    assert "swarm agent: refused: unstable at a 20 ms period" in capsys.readouterr().err


def test_the_launcher_refuses_unstable_gains_before_starting_anything(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r"
    assert swarm(["launch", "thesis-4.3.1", "--mode", "realtime", "--duration", "1", "--out", str(out), "--quiet"]) == 2
    said = capsys.readouterr().err
    assert "sampled-stability" in said and "5.33 ms" in said, said


def test_a_sensing_radius_beyond_the_cells_is_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """With partitioned keys a robot hears the cells around its own only: the filter could miss a robot."""
    from swarm.scenario.demo import switching_demo

    s = switching_demo(duration_s=1.0)
    data = s.model_dump(mode="json")
    data["graph"]["cell_m"] = 2.0 * (data["graph"]["radius_m"] + data["graph"]["hysteresis_m"])
    data["limits"] = {"v_max_m_s": 2.0, "omega_max_rad_s": 20.0}
    data["safety"] = {"safety_distance_m": 0.05, "sensing_radius_m": 3.0 * data["graph"]["cell_m"]}
    path = tmp_path / "sensing.json"
    path.write_text(json.dumps(data))
    code = swarm(["launch", str(path), "--mode", "lockstep", "--duration", "1", "--out", str(tmp_path / "o")])
    said = capsys.readouterr()
    assert code == 2, said
    assert "sensing radius" in said.err and "cell_m" in said.err, said


@pytest.mark.parametrize(
    ("spec", "message"), [("3-1", "must be ids and ranges"), ("1,1", "names a robot twice"), ("0-2", "outside")]
)
def test_a_host_rejects_bad_agent_lists(spec: str, message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert agents.host.main(["thesis-4.3.1", "--agents", spec]) == 2
    err = capsys.readouterr().err
    assert message in err, (spec, err)
