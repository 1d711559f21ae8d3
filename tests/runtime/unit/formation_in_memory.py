"""A whole formation in one process over the in-memory bus: supervisor and agent nodes (and an attacker)."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import numpy as np

from swarm.io.results import read_trajectory_csv
from swarm.runtime.bus import MemoryBus, MemoryNetwork
from swarm.runtime.node.agent import AgentNode, AgentOptions, run_agents
from swarm.runtime.supervisor.supervisor import Supervisor
from swarm.scenario import Scenario

Attack = Callable[[MemoryBus, Supervisor], Awaitable[None]]


async def _run(
    scenario: Scenario, out: Path, mode: str, hosts: list[list[int]], attack: Attack | None, options: AgentOptions
) -> tuple[dict[str, Any], list[AgentNode]]:
    net = MemoryNetwork()
    with net.session() as sup_bus, net.session() as attacker:
        sup = Supervisor(scenario, mode, sup_bus, out, join_timeout_s=5.0)
        sessions = [net.session() for _ in hosts]
        try:
            runs = [run_agents(bus, scenario.formation, ids, options) for bus, ids in zip(sessions, hosts, strict=True)]
            extra = [attack(attacker, sup)] if attack is not None else []
            results = await asyncio.gather(sup.run(), *runs, *extra)
        finally:
            for s in sessions:
                s.close()
    return results[0], list(results[1 : 1 + len(hosts)])


def run_in_memory(
    scenario: Scenario,
    out: Path,
    mode: str = "lockstep",
    hosts: list[list[int]] | None = None,
    attack: Attack | None = None,
    options: AgentOptions | None = None,
) -> tuple[dict[str, Any], list[AgentNode]]:
    hosts = hosts or [[i] for i in range(1, scenario.size + 1)]
    opts = options or AgentOptions(reference_timeout_s=5.0)
    return asyncio.run(asyncio.wait_for(_run(scenario, out, mode, hosts, attack, opts), 120))


def trajectory(out: Path, n: int) -> dict[str, np.ndarray]:
    cols = read_trajectory_csv(out / "trajectory.csv")
    return {k: v.reshape(-1, n) for k, v in cols.items()}
