"""examples/custom_law.py and examples/custom_plant.py, run as a user runs them: each runs its
plug-in in the simulator (discrete, continuous), in lockstep with one process per robot and with
two hosts, and in realtime; the figures it prints are checked (lockstep equals the discrete
simulation to 1e-9 m in both layouts; the formation error falls; every launch completes)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NUMBER = r"([0-9.e+-]+)"


@pytest.mark.process
@pytest.mark.parametrize("script", ["custom_law.py", "custom_plant.py"])
def test_an_example_runs_its_plug_in_in_every_mode_and_prints_its_figures(script: str, tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if not k.upper().startswith("SWARM_")}
    env["PYTHONPATH"] = str(ROOT)  # swarm from this checkout; the example's folder is the script's own
    env["TMPDIR"] = str(tmp_path)  # the launches' results directories
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    out = done.stdout
    assert done.returncode == 0, out + done.stderr
    start, end = (
        float(x) for x in re.findall(rf"simulator \(discrete\): formation error {NUMBER} m -> {NUMBER} m", out)[0]
    )
    assert end < start / 3, out
    continuous = float(re.findall(rf"simulator \(continuous\): final formation error {NUMBER} m", out)[0])
    assert abs(continuous - end) < 0.01, out  # the held inputs at 5 ms are close to the continuous loop
    lockstep = re.findall(
        rf"lockstep \((.+?)\): final formation error {NUMBER} m, outcome (\w+), "
        rf"max \|lockstep - discrete\| = {NUMBER} m",
        out,
    )
    assert [layout for layout, *_ in lockstep] == ["one process per robot", "two hosts"], out
    for _, error, outcome, diff in lockstep:
        assert outcome == "completed" and float(diff) <= 1e-9 and abs(float(error) - end) <= 1e-9, out
    realtime = re.findall(rf"realtime: final formation error {NUMBER} m, outcome (\w+)", out)
    assert realtime and realtime[0][1] == "completed" and float(realtime[0][0]) < start / 3, out
    assert out.strip().endswith("lockstep equals discrete to 1e-9 m: yes"), out
