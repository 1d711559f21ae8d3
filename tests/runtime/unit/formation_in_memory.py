"""A whole formation in one process over the in-memory bus: supervisor and agent nodes (and an attacker)."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import numpy as np

from swarm.results import read_trajectory_csv
from swarm.runtime.bus import MemoryBus, MemoryNetwork
from swarm.runtime.clock import LocalClock, VirtualClock
from swarm.runtime.node.agent import AgentNode, AgentOptions, run_agents
from swarm.runtime.supervisor.supervisor import Supervisor, SupervisorOptions
from swarm.scenario import Scenario

Attack = Callable[[MemoryBus, Supervisor], Awaitable[None]]


async def _run(
    scenario: Scenario,
    out: Path,
    mode: str,
    hosts: list[list[int]],
    attack: Attack | None,
    options: AgentOptions,
    clock: LocalClock | None,
) -> tuple[dict[str, Any], list[AgentNode]]:
    net = MemoryNetwork()
    with net.session() as sup_bus, net.session() as attacker:
        sup_options = (
            SupervisorOptions(join_timeout_s=5.0)
            if clock is None
            else SupervisorOptions(join_timeout_s=5.0, clock=clock)
        )
        sup = Supervisor(scenario, mode, sup_bus, out, sup_options)
        sessions = [net.session() for _ in hosts]
        try:
            runs = [
                run_agents(bus, scenario.formation, ids, options, clock=clock)
                for bus, ids in zip(sessions, hosts, strict=True)
            ]
            extra = [attack(attacker, sup)] if attack is not None else []
            tasks = [asyncio.ensure_future(c) for c in (sup.run(), *runs, *extra)]
            try:
                results = await asyncio.gather(*tasks)
            finally:  # one that raised leaves the others waiting: end them here, on this loop
                for task in tasks:
                    task.cancel()
                await asyncio.gather(*tasks, return_exceptions=True)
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
    clock: VirtualClock | None = None,
) -> tuple[dict[str, Any], list[AgentNode]]:
    """Run the formation (one node per robot unless `hosts` groups them) to its end; with `clock`,
    the supervisor and every node on that one VirtualClock, whose loop jumps over idle time. A
    realtime run always has one (a fresh one unless given): it then takes the same course on an idle
    machine and on a loaded one, and no wall time."""
    hosts = hosts or [[i] for i in range(1, scenario.size + 1)]
    if clock is None and mode == "realtime":
        clock = VirtualClock()
    opts = options or AgentOptions(reference_timeout_s=5.0)
    main = asyncio.wait_for(_run(scenario, out, mode, hosts, attack, opts, clock), 120)
    return asyncio.run(main) if clock is None else clock.run(main)


def trajectory(out: Path, n: int) -> dict[str, np.ndarray]:
    cols = read_trajectory_csv(out / "trajectory.csv")
    return {k: v.reshape(-1, n) for k, v in cols.items()}
