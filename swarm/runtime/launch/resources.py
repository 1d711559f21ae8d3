"""The resource check before `swarm launch` starts processes: memory and cores, with a way out.

Figures measured on a 2-core x86-64 machine (Python 3.11, zenoh 1.10): the RSS of each process of a
running formation (thesis-4.4 with one robot per process, demo-switching -n 200 --hosts 2).
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swarm.exceptions import SwarmError
from swarm.runtime.launch.plan import Plan

AGENT_PROCESS_MIB = 68.0  # an agent process (one robot): 67-68 MiB
ROBOT_IN_HOST_MIB = 0.5  # each robot more in a host process: 86-116 MiB with 100 robots
SUPERVISOR_MIB = 70.0  # the supervisor at the start of a run ...
RECORDED_STATE_KIB = 1.5  # ... and what it holds per recorded state (robots x ticks)
DASHBOARD_MIB = 250.0  # 142 MiB a few seconds in, growing with what it has drawn
#: More single-robot processes than this per core are refused (use --hosts).
PROCESSES_PER_CORE = 64


class ResourceError(SwarmError):
    """The machine cannot hold the processes a launch would start."""


@dataclass(frozen=True)
class Resources:
    processes: int  # robot processes
    robot_mib: float
    supervisor_mib: float
    other_mib: float  # the dashboard

    @property
    def total_mib(self) -> float:
        return self.robot_mib + self.supervisor_mib + self.other_mib


def estimate(plan: Plan, hosts: int | None = None) -> Resources:
    """The memory a launch needs (figures above), with `hosts` host processes instead of the plan's."""
    hosts = plan.hosts if hosts is None else hosts
    n = len(plan.robot_ids)
    processes = min(hosts, n) if hosts > 0 else n
    robot = processes * AGENT_PROCESS_MIB + (n - processes) * ROBOT_IN_HOST_MIB
    states = n * plan.scenario.duration_s / plan.period_s
    supervisor = SUPERVISOR_MIB + states * RECORDED_STATE_KIB / 1024
    return Resources(processes, robot, supervisor, DASHBOARD_MIB if plan.dashboard is not None else 0.0)


def available_memory_mib() -> float | None:
    """Memory available to new processes (Linux's MemAvailable, what psutil.virtual_memory()
    .available reports; elsewhere psutil's if installed), or None if unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return float(line.split()[1]) / 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        psutil: Any = importlib.import_module("psutil")
        return float(psutil.virtual_memory().available) / 2**20
    except (ImportError, AttributeError, OSError):
        return None


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _size(mib: float) -> str:
    return f"{mib / 1024:.1f} GiB" if mib >= 1024 else f"{mib:.0f} MiB"


def check_resources(plan: Plan, available_mib: float | None = None, n_cores: int | None = None) -> Resources:
    """Refuse (ResourceError, one line) a launch this machine cannot hold: more memory than is
    available, or more single-robot processes than PROCESSES_PER_CORE per core."""
    need = estimate(plan)
    available_mib = available_memory_mib() if available_mib is None else available_mib
    n_cores = n_cores or cores()
    n = len(plan.robot_ids)
    suggested = max(1, min(n_cores, n))
    fits = estimate(plan, suggested)
    instead = f"--hosts {suggested} (about {_size(fits.total_mib)})"
    if available_mib is not None and need.total_mib > available_mib:
        what = f"{need.processes} robot processes need about {_size(need.robot_mib)}"
        if plan.hosts == 0:
            what += f" ({AGENT_PROCESS_MIB:g} MiB each)"
        what += f" and the supervisor's recording about {_size(need.supervisor_mib)}"
        if fits.total_mib <= available_mib and fits.processes < need.processes:
            hint = f"run the robots in a few processes with {instead}"
        else:
            hint = "record less (a shorter --duration, a longer --dt) or run fewer robots"
        raise ResourceError(f"{what}; {_size(available_mib)} of memory is available: {hint}, or --force")
    if plan.hosts == 0 and n > PROCESSES_PER_CORE * n_cores:
        raise ResourceError(
            f"{n} single-robot processes on {n_cores} cores are more than {PROCESSES_PER_CORE} per core: run the "
            f"robots in a few processes with {instead}, or --force"
        )
    return need
