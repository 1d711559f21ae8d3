"""A realtime mission in virtual time: thesis-4.4's 60 s over the in-memory bus, the supervisor and
the agent node on one VirtualClock (its loop jumps to the next timer whenever every task waits),
recorded whole and the same, bit for bit, on every run. The wall time it took is printed, never
asserted (speed is measured, not unit-tested)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from swarm.results import read_trajectory_csv
from swarm.runtime.clock import VirtualClock
from swarm.scenario import load_scenario

from .formation_in_memory import run_in_memory

SCENARIO = load_scenario("thesis-4.4")
#: All four robots in one host node (four nodes, one per robot, take longer and run the same way).
HOSTS = [[1, 2, 3, 4]]


def realtime_in_virtual_time(out: Path) -> tuple[dict[str, Any], float]:
    """The mission's summary and the virtual time it ended at."""
    clock = VirtualClock()
    began = time.perf_counter()
    summary, _ = run_in_memory(SCENARIO, out, "realtime", HOSTS, clock=clock)
    print(f"thesis-4.4, 60 s realtime in virtual time: {time.perf_counter() - began:.2f} s of wall time")
    return summary, clock.now()


def test_a_60_s_realtime_mission_runs_in_virtual_time_whole_and_the_same_every_time(tmp_path: Path) -> None:
    first, ended_at = realtime_in_virtual_time(tmp_path / "first")
    second, _ = realtime_in_virtual_time(tmp_path / "second")
    steps = round(SCENARIO.duration_s / SCENARIO.dt_s)
    assert SCENARIO.duration_s == 60.0 and ended_at >= 60.0
    for summary in (first, second):
        rt = summary["runtime"]
        assert rt["stopped"] == "completed" and rt["lost"] == [], rt
        assert rt["ticks_recorded"] == rt["ticks_planned"] == steps + 1 and rt["samples_missing"] == 0, rt
    cols = read_trajectory_csv(tmp_path / "first" / "trajectory.csv")
    ticks = np.rint(cols["t"] / SCENARIO.dt_s).astype(int)
    for agent in range(1, SCENARIO.size + 1):  # every tick of the 60 s, of every robot
        assert sorted(ticks[cols["agent"] == agent]) == list(range(steps + 1)), agent
    first_csv, second_csv = (tmp_path / d / "trajectory.csv" for d in ("first", "second"))
    assert first_csv.read_bytes() == second_csv.read_bytes()
