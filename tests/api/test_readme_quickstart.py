"""The README's Quick start, third command (the Python API), run as the README gives it."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def quick_start_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = text.split("## Quick start", 1)[1].split("```sh", 1)[1].split("```", 1)[0]
    return [line for line in block.splitlines() if line.strip() and not line.lstrip().startswith("#")]


@pytest.mark.process
def test_the_third_quick_start_command_simulates_and_prints_a_frame(tmp_path: Path) -> None:
    commands = quick_start_commands()
    assert len(commands) == 3, commands
    argv = shlex.split(commands[2])
    assert argv[0] == ".venv/bin/python" and argv[1] == "-c", argv
    out = subprocess.run([sys.executable, *argv[1:]], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "Run('thesis-4.3.1', mode='discrete', robots=3" in out.stdout, out.stdout
    assert re.search(r"^75002\s+50\.0\s+3\s", out.stdout, re.M), out.stdout  # the last row: robot 3 at t = 50 s
    final = float(out.stdout.rsplit("final I:", 1)[1])
    assert 0.0 <= final < 1e-6, final  # thesis-4.3.1 forms its shape: I(t) -> 0
