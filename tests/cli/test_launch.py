"""`swarm launch`'s flags that were missing or wrong: --graph and --zenoh-config (which the agents
and the supervisor have), --serve with --bind/--grpc-port/--web-port and the URL it prints; and
the default --out. The launch itself is a stand-in (conftest.launched): nothing starts."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from swarm.cli import main
from swarm.runtime.launch.plan import Plan, commands

PEER = Path(__file__).resolve().parents[2] / "swarm" / "zenoh" / "peer.json5"


def flag_value(cmd: list[str], flag: str) -> list[str]:
    return [cmd[k + 1] for k, a in enumerate(cmd[:-1]) if a == flag]


def test_launch_graph_is_the_run_s_graph(
    tmp_path: Path, launched: list[Plan], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "ring"
    assert main(["launch", "thesis-4.4", "--graph", "ring", "--mode", "lockstep", "--quiet", "--out", str(out)]) == 0
    [plan] = launched
    assert plan.scenario.graph.kind == "ring"
    written = json.loads(plan.scenario_file.read_text())  # what every child reads
    assert written["graph"]["kind"] == "ring"


def test_launch_hands_its_zenoh_config_to_every_child(tmp_path: Path, launched: list[Plan]) -> None:
    argv = ["launch", "thesis-4.4", "--zenoh-config", str(PEER), "--dashboard", "--quiet", "--out", str(tmp_path)]
    assert main(argv) == 0
    [plan] = launched
    cmds = commands(plan, "tcp/127.0.0.1:7448", "tcp/127.0.0.1:7449")
    assert set(cmds) == {"supervisor", "dashboard", *(f"agent-{i}" for i in range(1, 5))}
    for name, cmd in cmds.items():
        assert flag_value(cmd, "--zenoh-config") == [str(PEER.resolve())], name
    for name in ("dashboard", "agent-1", "agent-4"):  # not the config's listen endpoints: one port each
        assert flag_value(cmds[name], "--listen") == ["tcp/127.0.0.1:0"], name
    assert flag_value(cmds["supervisor"], "--listen") == ["tcp/127.0.0.1:7448"]


def test_launch_refuses_a_zenoh_config_that_is_not_there_before_anything_starts(
    tmp_path: Path, launched: list[Plan], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["launch", "--zenoh-config", str(tmp_path / "no.json5"), "--quiet", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err == f"swarm: --zenoh-config: Zenoh config '{tmp_path / 'no.json5'}' does not exist\n"
    assert launched == []


def test_launch_serve_takes_the_dashboard_s_address_and_prints_the_viewer_s_url(
    tmp_path: Path, launched: list[Plan], capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["launch", "--serve", "--bind", "0.0.0.0", "--web-port", "9191", "--grpc-port", "9877", "--quiet"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    [plan] = launched
    assert plan.dashboard == [
        *("--save", str(tmp_path / "dashboard.rrd"), "--serve"),
        *("--bind", "0.0.0.0", "--grpc-port", "9877", "--web-port", "9191"),
    ]
    said = capsys.readouterr().out
    assert "swarm launch: web viewer: http://0.0.0.0:9191/?url=rerun+http://0.0.0.0:9877/proxy\n" in said
    # the README's: `--serve` alone, on 127.0.0.1 with the default ports
    assert main(["launch", "--serve", "--quiet", "--out", str(tmp_path / "b")]) == 0
    assert "web viewer: http://127.0.0.1:9090/?url=rerun+http://127.0.0.1:9876/proxy" in capsys.readouterr().out
    assert launched[1].dashboard == ["--save", str(tmp_path / "b" / "dashboard.rrd"), "--serve"]


def test_launch_without_out_writes_runs_scenario_mode(
    tmp_path: Path, launched: list[Plan], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["launch", "thesis-4.4", "--mode", "lockstep", "--quiet"]) == 0
    assert launched[0].out_dir == Path("runs/thesis-4.4-lockstep")
    assert "-> runs/thesis-4.4-lockstep/" in capsys.readouterr().out
