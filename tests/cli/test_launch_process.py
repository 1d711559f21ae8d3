"""A real `swarm launch` with the flags it lacked: --graph and --zenoh-config reach every child,
and the formation runs (lockstep, so the run's numbers do not depend on the machine's load)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

PEER = Path(__file__).resolve().parents[2] / "swarm" / "zenoh" / "peer.json5"


@pytest.mark.process
def test_a_launch_with_graph_and_zenoh_config_runs(tmp_path: Path) -> None:
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "swarm.cli", "launch", "thesis-4.4", "--mode", "lockstep", "--duration", "1"]
    cmd += ["--graph", "ring", "--zenoh-config", str(PEER), "--quiet", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=240, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stdout + done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["graph"]["kind"] == "ring" and summary["runtime"]["stopped"] == "completed"
    commands = (out / "logs" / "commands.sh").read_text()
    assert commands.count(f"--zenoh-config {PEER.resolve()}") == 1 + 4  # the supervisor and each robot
