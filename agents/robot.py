"""A robot agent process: `swarm agent --id I [SCENARIO]` (or python -m agents.robot).

The scenario is the fallback until the supervisor's reference arrives (and the robot's start
pose); the supervisor's reference decides the run.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from agents.common import add_flags, add_zenoh_flags, agent_options, run_node, run_robots, zenoh_conf
from swarm.runtime.bus.zenoh_bus import ZenohBus
from swarm.settings import Settings


def build_parser(p: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = p or argparse.ArgumentParser(prog="swarm agent", description="Run one robot of a formation.")
    add_flags(p, "scenario", "id", "formation", "max_age", "dt", "pose", "allow", "reference_timeout", "log_level")
    add_flags(p, "max_perturbation", "supervisor_grace", "orphan_timeout", "phase")
    add_zenoh_flags(p, "endpoint to listen on (default tcp/127.0.0.1:0)")
    return p


async def node(settings: Settings) -> None:
    fallback = settings.run_scenario()
    ids = settings.robot_ids(fallback)
    options = agent_options(settings, ids)  # refused here, before a session opens
    with ZenohBus(zenoh_conf(settings, "agent")) as bus:
        await run_robots(bus, settings.formation, ids, options)


def main(argv: Sequence[str] | None = None, args: argparse.Namespace | None = None) -> int:
    from swarm.runtime.node.agent import AgentRefused

    args = args or build_parser().parse_args(argv)
    return run_node("swarm agent", args, node, {AgentRefused: (3, "refused: ")})


if __name__ == "__main__":
    raise SystemExit(main())
