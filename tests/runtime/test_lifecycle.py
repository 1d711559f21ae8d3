"""`swarm launch` over real processes: SIGTERM stops everything and keeps a valid recording; with
--restart never an agent's death stops the run. (Live changes of the reference:
tests/runtime/unit/test_retune.py.)"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest

from swarm.results import read_trajectory_csv

from .harness import launched

pytestmark = pytest.mark.process


def processes_mentioning(text: str) -> list[int]:
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in cmd:
            pids.append(int(d.name))
    return pids


def test_sigterm_to_launch_stops_everything_and_keeps_a_valid_recording(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    with launched(out, "demo", "--duration", "60", timeout=90) as (launch, _):
        time.sleep(3.0)
        assert len(processes_mentioning(str(out))) >= 7  # supervisor + 6 agents
        launch.send_signal(signal.SIGTERM)
        stdout, stderr = launch.communicate(timeout=60)
    assert launch.returncode == 130, stdout + stderr
    assert processes_mentioning(str(out)) == []
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runtime"]["stopped"] == "interrupted"
    cols = read_trajectory_csv(out / "trajectory.csv")
    assert 2.0 < cols["t"].max() < 60.0 and set(cols["agent"]) == set(range(1, 7))
    # The command line of every child is on record, so an agent can be restarted by hand.
    lines = (out / "logs" / "commands.sh").read_text().splitlines()
    for i in range(1, 7):
        assert any("agents.robot" in line and f"--id {i} " in f"{line} " for line in lines), (i, lines)


def test_launch_with_restart_never_stops_everything_when_an_agent_dies(tmp_path: Path) -> None:
    """--restart never: the behaviour before restarts (tests/runtime/test_launcher_faults.py has
    the default, on-failure)."""
    out = tmp_path / "demo"
    with launched(out, "demo", "--duration", "60", "--restart", "never", timeout=90) as (launch, _):
        time.sleep(2.0)
        victim = [
            p
            for p in processes_mentioning(str(out / "scenario.input.json"))
            if "--id 2 " in (Path(f"/proc/{p}/cmdline").read_bytes().replace(b"\0", b" ").decode() + " ")
        ]
        assert victim
        os.kill(victim[0], signal.SIGKILL)
        stdout, stderr = launch.communicate(timeout=60)
    assert launch.returncode == 1, stdout + stderr
    assert "agent-2 exited with -9" in stderr and "not restarted: --restart never" in stdout
    assert processes_mentioning(str(out)) == []
    record = json.loads((out / "launcher.json").read_text())
    assert record["aborted"] == "agent-2 failed" and [e["kind"] for e in record["events"]] == ["agent-exited"]
