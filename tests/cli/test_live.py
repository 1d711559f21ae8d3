"""The live commands' rough edges: `perturb --dx` alone (dy 0), `swarm recover OUT` (documented in
docs/runtime.md, now a command), and the supervisor's default --out. No Zenoh session opens: the
bus is a stand-in."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

import pytest

from swarm.cli import main
from swarm.runtime.protocol.messages import AgentState, PerturbAck, encode
from swarm.runtime.recording.stream import StreamWriter
from swarm.scenario import load_scenario

DT = 0.002


class NoBus:
    """Stands in for ZenohBus: opens nothing."""

    def __init__(self, config: Any) -> None:
        pass

    def __enter__(self) -> NoBus:
        return self

    def __exit__(self, *exc: object) -> None:
        pass


@pytest.fixture
def perturbations(monkeypatch: pytest.MonkeyPatch) -> list[tuple[int, float, float]]:
    """What `swarm perturb` asks the supervisor for (agent, dx, dy); the agent applies it."""
    import swarm.runtime.bus.zenoh_bus as zenoh_bus
    import swarm.runtime.supervisor.supervisor as supervisor

    asked: list[tuple[int, float, float]] = []

    async def request(bus: Any, formation: str, agent: int, dx: float, dy: float, timeout_s: float) -> PerturbAck:
        asked.append((agent, dx, dy))
        return PerturbAck(agent=agent, applied=True, t=3.0, tick=150, x=1.0 + dx, y=2.0 + dy)

    monkeypatch.setattr(zenoh_bus, "ZenohBus", NoBus)
    monkeypatch.setattr(supervisor, "request_perturbation", request)
    return asked


def test_perturb_dx_alone_displaces_in_x_only(
    perturbations: list[tuple[int, float, float]], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["perturb", "--agent", "2", "--dx", "0.1"]) == 0
    assert perturbations == [(2, 0.1, 0.0)]
    assert (
        capsys.readouterr().out == "agent 2 displaced by (0.1, 0) m at t = 3.000 s (tick 150); now at (1.100, 2.000)\n"
    )
    assert main(["perturb", "--agent", "3", "--dy", "-0.2"]) == 0
    assert perturbations[-1] == (3, 0.0, -0.2)


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--dx", "0.1"], "swarm: perturb needs --agent: the robot to displace (and --dx and/or --dy, in metres)\n"),
        (["--agent", "2"], "swarm: perturb needs --dx and/or --dy: how far to displace agent 2 [m] (each default 0)\n"),
    ],
)
def test_perturb_without_a_robot_or_a_displacement_says_what_it_needs(
    perturbations: list[tuple[int, float, float]], capsys: pytest.CaptureFixture[str], argv: list[str], says: str
) -> None:
    assert main(["perturb", *argv]) == 2
    assert capsys.readouterr().err == says and perturbations == []


def write_stream(out: Path, ticks: int, *, stopped: str | None = None) -> None:
    """A supervisor's recording stream, as one killed after `ticks` ticks leaves it."""
    s = load_scenario("thesis-4.3.1").replace(duration_s=10 * DT, dt_s=DT, perturbations=[], formation="f")
    w = StreamWriter(out / "stream", 1)
    w.start({"formation": "f", "scenario_json": s.model_dump_json(), "mode": "lockstep", "period_s": DT,
             "run": "r1", "segment": 1, "revision": 1, "adopted_at_t": None, "violations": []})  # fmt: skip
    w.event({"t": 0.0, "kind": "run-started", "agents": [1, 2, 3]})
    for k in range(ticks):
        for a in (1, 2, 3):
            msg = AgentState(agent=a, seq=k + 1, tick=k, t=k * DT, x=float(a), y=0.1 * k, theta=0.0,
                             e_x=0.0, e_y=0.0, theta_e=0.0, input_tick=k, neighbours=[])  # fmt: skip
            w.state(encode(msg), k * DT)
    if stopped:
        w.event({"t": (ticks - 1) * DT, "kind": "stopped", "agents": [], "reason": stopped})
    w.close()


def test_recover_rebuilds_the_results_from_the_stream(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write_stream(tmp_path, 4)
    assert main(["recover", str(tmp_path)]) == 0
    said = capsys.readouterr().out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["runtime"]["stopped"] == "aborted" and summary["runtime"]["ticks_recorded"] == 4
    assert "swarm recover: run aborted (supervisor died)\n" in said
    assert f"swarm recover: results rebuilt from {tmp_path}/stream/ in {tmp_path}/" in said
    assert (tmp_path / "trajectory.csv").read_text().count("\n") == 1 + 4 * 3
    # The supervisor's own results are not replaced unless --force.
    assert main(["recover", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"swarm: {tmp_path} already holds the supervisor's results (summary.json): nothing to recover; "
        "--force rebuilds them from the stream all the same\n"
    )
    assert main(["recover", str(tmp_path), "--force"]) == 0


def test_recover_keeps_a_clean_end_and_refuses_a_run_without_a_stream(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    write_stream(tmp_path / "clean", 3, stopped="completed")
    assert main(["recover", str(tmp_path / "clean")]) == 0
    assert "swarm recover: run completed\n" in capsys.readouterr().out
    sim = tmp_path / "sim"
    assert main(["simulate", "thesis-4.3.1", "--duration", "0.5", "--out", str(sim)]) == 0
    capsys.readouterr()
    assert main(["recover", str(sim)]) == 2
    assert capsys.readouterr().err == (
        f"swarm: {sim} holds no recording stream (stream/): only the --out of `swarm launch` or "
        "`swarm supervisor` has one (a simulated run needs no recovery)\n"
    )


def test_the_supervisor_s_default_out_is_runs_scenario_mode(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import agents.supervisor as supervisor
    from swarm.cli.flags import settings_from

    class Opened(Exception):
        pass

    def refuse(config: Any) -> None:
        raise Opened

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(supervisor, "ZenohBus", refuse)  # stop where the session would open
    args = supervisor.build_parser().parse_args(["thesis-4.4", "--mode", "lockstep"])
    with pytest.raises(Opened):
        asyncio.run(supervisor.node(settings_from(args)))
    assert [p.name for p in (tmp_path / "runs").iterdir()] == ["thesis-4.4-lockstep"]
