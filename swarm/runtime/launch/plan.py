"""What `swarm launch` starts: the plan, and the command line of every child."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from swarm.scenario import Scenario
from swarm.scenario.model import RangeGraph

RESTART_POLICIES = ("on-failure", "never")
MAX_RESTARTS = 5
RESTART_BACKOFF_S = 0.25


@dataclass
class Plan:
    """What to start: the scenario (as written to scenario_file) and the options of the children."""

    scenario_file: Path
    scenario: Scenario
    mode: str
    period_s: float
    out_dir: Path
    allow: tuple[str, ...] = ()
    hosts: int = 0  # 0: one process per robot
    spread: bool = True  # realtime: robot process k of K ticks at t_k + k/K of a period (--phase)
    agents: list[int] | None = None  # default: all
    dashboard: list[str] | None = None  # the dashboard's own flags, or no dashboard
    connect: tuple[str, ...] = ()  # endpoints the supervisor and dashboard also connect to (observers)
    supervisor_args: tuple[str, ...] = ()
    agent_args: tuple[str, ...] = ()
    restart: str = "on-failure"  # or "never"
    max_restarts: int = MAX_RESTARTS
    restart_backoff_s: float = RESTART_BACKOFF_S

    @property
    def robot_ids(self) -> list[int]:
        return self.agents or list(range(1, self.scenario.size + 1))

    def robot_processes(self) -> list[tuple[str, str, list[int]]]:
        """(module, name, robot ids) of each robots' process, in start order."""
        ids = self.robot_ids
        if self.hosts > 0:  # several robots per process: `swarm host --agents a,b,...`
            chunks = [c for c in host_groups(self.scenario, ids, self.hosts) if c]
            return [("agents.host", f"host-{k + 1}", chunk) for k, chunk in enumerate(chunks)]
        return [("agents.robot", f"agent-{i}", [i]) for i in ids]


def host_groups(scenario: Scenario, ids: list[int], hosts: int) -> list[list[int]]:
    """Robots per host. A range graph: neighbours in space share a host (recursive bisection of
    the start positions along the wider axis), so a host hears the states of its own region and
    a border, not of the whole formation (with cells, it subscribes only there). A fixed graph:
    robot ids dealt round-robin."""
    if not isinstance(scenario.graph, RangeGraph):
        return [ids[k::hosts] for k in range(hosts)]
    xy = {i: scenario.robots[i - 1].initial[:2] for i in ids}
    return sorted((sorted(g) for g in _bisect(sorted(ids), xy, hosts)), key=lambda g: g[0])


def _bisect(ids: list[int], xy: dict[int, tuple[float, ...]], k: int) -> list[list[int]]:
    if k <= 1 or len(ids) <= 1:
        return [ids] + [[] for _ in range(k - 1)]
    spread = [max(xy[i][a] for i in ids) - min(xy[i][a] for i in ids) for a in (0, 1)]
    axis = 0 if spread[0] >= spread[1] else 1
    order = sorted(ids, key=lambda i: (xy[i][axis], xy[i][1 - axis], i))
    k1 = k // 2
    cut = round(len(order) * k1 / k)
    return _bisect(order[:cut], xy, k1) + _bisect(order[cut:], xy, k - k1)


def commands(plan: Plan, endpoint: str, launcher: str) -> dict[str, list[str]]:
    """Every child's command line, by name, in start order (supervisor, dashboard, robots)."""
    py, s = sys.executable, plan.scenario
    scenario, out = str(plan.scenario_file.resolve()), str(plan.out_dir.resolve())
    also = [a for ep in plan.connect for a in ("--connect", ep)]
    allow = ["--allow", *plan.allow] if plan.allow else []
    cmds = {
        "supervisor": [
            *(py, "-m", "agents.supervisor", scenario, "--mode", plan.mode, "--dt", repr(plan.period_s)),
            *("--duration", repr(s.duration_s), "--out", out, "--formation", s.formation),
            *("--listen", endpoint, "--connect", launcher, *also, *plan.supervisor_args, *allow),
        ]
    }
    if plan.dashboard is not None:
        cmds["dashboard"] = [
            *(py, "-m", "agents.dashboard", "--connect", endpoint, "--connect", launcher, *also),
            *("--formation", s.formation, *plan.dashboard),
        ]
    processes = plan.robot_processes()
    for k, (module, name, chunk) in enumerate(processes):
        which = ["--agents", ",".join(map(str, chunk))] if module == "agents.host" else ["--id", str(chunk[0])]
        phase = ["--phase", repr(k / len(processes))] if plan.spread and plan.mode == "realtime" and k else []
        cmds[name] = [
            *(py, "-m", module, scenario, *which, "--connect", endpoint, "--formation", s.formation),
            *(*plan.agent_args, *phase, *allow),
        ]
    return cmds
