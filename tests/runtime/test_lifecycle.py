"""Launcher and supervisor lifecycle: signals, failures, live changes of the reference."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np

from swarm.core.reference import desired_states
from swarm.io.results import read_trajectory_csv

from .harness import Formation, launched, swarm_cmd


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


def test_retune_changes_the_reference_of_a_running_formation(tmp_path: Path) -> None:
    """A new trajectory put in force mid-run: every agent adopts revision 2 and follows it."""
    from swarm.scenario.demo import switching_demo

    base = switching_demo(duration_s=25.0)
    scenario_file = tmp_path / "demo.json"
    scenario_file.write_text(base.model_dump_json())
    moved = base.reference.model_dump()
    moved["trajectory"]["centre"] = [0.5, 0.0]
    retuned = base.replace(reference=moved, gains={"c_e": [2.0, 3.0], "c_sigma": [1.0, 2.0]})
    new_file = tmp_path / "moved.json"
    new_file.write_text(retuned.model_dump_json())
    f = Formation(tmp_path, str(scenario_file), "realtime", duration=25.0, formation="demo")
    try:
        for i in range(1, 7):
            f.start_agent(i)
        f.wait_event("run-started")
        time.sleep(10.0)
        p = subprocess.run(
            swarm_cmd("retune", str(new_file), "--connect", f.endpoint), capture_output=True, text=True, timeout=30
        )
        assert p.returncode == 0, p.stdout + p.stderr
        assert "revision 2" in p.stdout
        bad = base.replace(gains={"c_e": [-1.0, 2.0], "c_sigma": [1.0, 2.0]})
        bad_file = tmp_path / "bad.json"
        bad_file.write_text(bad.model_dump_json())
        p = subprocess.run(
            swarm_cmd("retune", str(bad_file), "--connect", f.endpoint), capture_output=True, text=True, timeout=30
        )
        assert p.returncode == 1 and "positive-gains" in p.stderr
        assert f.wait_supervisor(60) == 0
    finally:
        f.stop()
    events = f.events()
    changed = [e for e in events if e["kind"] == "reference-changed"]
    assert len(changed) == 1 and changed[0]["revision"] == 2
    cols = read_trajectory_csv(f.out / "trajectory.csv")
    # After the change the desired points moved by 0.5 m in x; the robots close that gap again.
    err = np.hypot(cols["e_x"], cols["e_y"])
    t_change = changed[0]["t"]
    jump = err[(cols["t"] > t_change) & (cols["t"] < t_change + 1.0)].max()
    end = err[cols["t"] >= cols["t"].max() - 0.5].max()
    assert jump > 0.3 and end < 0.4 * jump, (jump, end)
    late = cols["t"] > changed[0]["t"] + 0.2
    ref = retuned.reference
    d = desired_states(ref.trajectory, ref.shape, cols["t"][late], ref.heading)
    rows = np.arange(late.sum())
    x_d = cols["x"][late] + cols["e_x"][late]
    np.testing.assert_allclose(x_d, d.p[rows, cols["agent"][late] - 1, 0], atol=1e-9)
