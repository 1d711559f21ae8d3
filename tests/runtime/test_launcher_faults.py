"""Faults under `swarm launch`, over real processes and real Zenoh: an agent killed mid-run is
restarted by the launcher where its robot was, the others keep formation, and the run says it
was degraded."""

from __future__ import annotations

import json
import math
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from swarm.scenario import load_scenario
from swarm.sim import simulate

from .harness import child_processes, launched, recorded_states

pytestmark = pytest.mark.process

DURATION_S = 12.0
KILL_AFTER_S = 3.0
VICTIM = 2


def _pid_of_agent(launcher: int, agent: int) -> int:
    for pid, cmd in child_processes(launcher).items():
        if "agents.robot" in cmd and cmd[cmd.index("--id") + 1] == str(agent):
            return pid
    raise AssertionError(f"no process of agent {agent} among {child_processes(launcher)}")


def test_kill_9_of_an_agent_restarts_it_where_its_robot_was_and_the_run_is_degraded(tmp_path: Path) -> None:
    out = tmp_path / "run"
    s = load_scenario("thesis-4.4")
    args = ("thesis-4.4", "--mode", "realtime", "--duration", str(DURATION_S))
    with launched(out, s.formation, *args) as (launch, lifecycle):
        time.sleep(KILL_AFTER_S)
        victim = _pid_of_agent(launch.pid, VICTIM)
        os.kill(victim, signal.SIGKILL)
        restarted = lifecycle.wait("agent-restarted", 30, alive=lambda: launch.poll() is None)
        assert restarted is not None and restarted.agents == [VICTIM], restarted
        new_pid = restarted.detail["pid"]
        assert new_pid != victim and _pid_of_agent(launch.pid, VICTIM) == new_pid
        stdout, stderr = launch.communicate(timeout=180)
    said = stdout + stderr
    assert child_processes(launch.pid) == {}

    # The outcome: degraded (exit 1), agent 2 lost for the gap, and the launch says what it did.
    assert launch.returncode == 1, said
    summary = json.loads((out / "summary.json").read_text())
    runtime = summary["runtime"]
    assert runtime["stopped"] == "degraded", runtime
    lost = runtime["lost"]
    assert [g["agent"] for g in lost] == [VICTIM], lost
    gap = lost[0]
    assert gap["back_t"] is not None and 0.0 < gap["gap_s"] < 10.0, gap
    assert f"agent-{VICTIM} exited with -9; restarting it" in said, said
    assert f"agent-{VICTIM} restarted (1 of 5)" in said, said
    assert "run degraded" in said and f"agent {VICTIM} away" in said, said
    record = json.loads((out / "launcher.json").read_text())
    assert [e["kind"] for e in record["events"]] == ["agent-exited", "agent-restarted"], record
    assert record["failures"] == [] and record["returncode"] == 1

    # Agent 2's own record: the last state before the kill and the first after the restart.
    states = recorded_states(out)
    mine = sorted((st for st in states if st.agent == VICTIM and st.tick >= 0), key=lambda st: st.t)
    t = np.array([st.t for st in mine])
    k = int(np.argmax(np.diff(t)))  # the gap
    before, after = mine[k], mine[k + 1]
    assert after.t - before.t > 0.5, (before.t, after.t)
    jump = math.hypot(after.x - before.x, after.y - before.y)
    home = math.hypot(before.x - s.robots[VICTIM - 1].initial[0], before.y - s.robots[VICTIM - 1].initial[1])
    print(
        f"agent {VICTIM}: last state t = {before.t:.3f} s at ({before.x:.4f}, {before.y:.4f}), first after the "
        f"restart t = {after.t:.3f} s at ({after.x:.4f}, {after.y:.4f}): {jump * 100:.2f} cm apart; "
        f"{home * 100:.1f} cm from its start pose; lost {gap}"
    )
    assert jump < 0.03, (before, after)  # where it was, not ...
    assert home > 2 * jump  # ... back at its start pose

    # The others kept formation: their states kept flowing through agent 2's gap ...
    for a in sorted({st.agent for st in states} - {VICTIM}):
        ts = np.array(sorted(st.t for st in states if st.agent == a and st.tick >= 0))
        during = ts[(ts >= before.t - 0.5) & (ts <= after.t + 0.5)]
        assert during.size and np.diff(during).max() < 0.5, (a, np.diff(during).max())
    # ... and every robot ends near where the centralised simulation's robots end.
    sim = simulate(s.replace(duration_s=DURATION_S), "discrete")
    sim_final = np.hypot(sim.e[-1, :, 0], sim.e[-1, :, 1])
    run_final = np.array(summary["metrics"]["final_e_norm_m"])
    print(f"final |e| [m]: run {np.round(run_final, 4).tolist()}, simulation {np.round(sim_final, 4).tolist()}")
    assert np.all(run_final < 2 * sim_final + 0.02), (run_final, sim_final)


def _launch_and_kill_the_supervisor(out: Path, mode: str, duration_s: float) -> tuple[int, str]:
    s = load_scenario("thesis-4.4")
    with launched(out, s.formation, "thesis-4.4", "--mode", mode, "--duration", str(duration_s)) as (launch, _):
        time.sleep(2.0)
        (pid,) = (p for p, cmd in child_processes(launch.pid).items() if "agents.supervisor" in cmd)
        os.kill(pid, signal.SIGKILL)
        stdout, stderr = launch.communicate(timeout=180)
    assert child_processes(launch.pid) == {}
    return launch.returncode, stdout + stderr


def test_kill_9_of_a_realtime_supervisor_restarts_it_and_it_adopts_the_formation(tmp_path: Path) -> None:
    from swarm.runtime.recording.outcome import exit_code

    out = tmp_path / "run"
    code, said = _launch_and_kill_the_supervisor(out, "realtime", DURATION_S)
    summary = json.loads((out / "summary.json").read_text())
    runtime = summary["runtime"]
    print(f"exit {code}; runtime: { {k: runtime.get(k) for k in ('stopped', 'segments', 'adopted_at_t', 'lost')} }")
    assert code == exit_code(summary) and runtime["stopped"] in ("completed", "degraded"), said
    assert runtime["segments"] == 2 and runtime["adopted_at_t"] is not None, runtime
    assert "supervisor exited with -9; restarting it" in said and "supervisor restarted (1 of 5)" in said, said
    record = json.loads((out / "launcher.json").read_text())
    assert [e["kind"] for e in record["events"]] == ["supervisor-exited", "supervisor-restarted"], record
    # The new supervisor recorded every robot after adopting them, to the end of the mission.
    states = recorded_states(out)
    late = {st.agent for st in states if st.t > runtime["adopted_at_t"] + 1.0}
    assert late == {1, 2, 3, 4} and max(st.t for st in states) >= DURATION_S - 0.1


def test_kill_9_of_a_lockstep_supervisor_keeps_the_recording_up_to_the_kill(tmp_path: Path) -> None:
    from swarm.results import read_trajectory_csv

    out = tmp_path / "run"
    code, said = _launch_and_kill_the_supervisor(out, "lockstep", 300.0)
    assert code == 2, said
    runtime = json.loads((out / "summary.json").read_text())["runtime"]
    assert runtime["stopped"] == "aborted" and runtime["reason"] == "supervisor died" and runtime["recovered"]
    assert "not restarted: a lockstep run cannot be adopted" in said and "rebuilt from its stream" in said, said
    assert "run aborted (supervisor died)" in said, said
    cols = read_trajectory_csv(out / "trajectory.csv")
    print(f"exit {code}; recorded up to t = {cols['t'].max():.2f} s of 300, {runtime['ticks_recorded']} ticks")
    assert 1.0 < cols["t"].max() < 300.0 and set(cols["agent"]) == {1, 2, 3, 4}
