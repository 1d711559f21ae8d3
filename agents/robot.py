"""A robot agent process: `swarm agent --id I SCENARIO` (or python -m agents.robot)."""

from __future__ import annotations

import argparse
import asyncio
import logging
import sys
from collections.abc import Sequence

from agents.common import add_zenoh_options, install_stop_handlers, pick, session_config, setup_logging
from swarm.exceptions import SwarmError
from swarm.runtime.agent import Agent, AgentRefused
from swarm.runtime.transport import DEFAULT_SUPERVISOR_ENDPOINT, open_session
from swarm.scenario import load_scenario

log = logging.getLogger("swarm.agent")


def build_parser(p: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = p or argparse.ArgumentParser(prog="swarm agent", description="Run one robot of a formation.")
    p.add_argument("scenario", nargs="?", help="scenario name or file (env SWARM_SCENARIO)")
    p.add_argument("--id", type=int, help="robot id 1..N (env SWARM_ID)")
    p.add_argument("--formation", help="formation name (env SWARM_FORMATION; default: the scenario's)")
    p.add_argument("--max-age", type=float, help="neighbour data older than this is not used [s] (default 0.25)")
    p.add_argument("--dt", type=float, help="realtime loop period [s] (default: the supervisor's, 0.02)")
    p.add_argument("--pose", help="start pose x,y,theta instead of the scenario's")
    p.add_argument("--allow", nargs="*", metavar="CONDITION", help="e.g. sampled-stability")
    p.add_argument("--reference-timeout", type=float, default=None, help="wait this long for a supervisor [s]")
    p.add_argument("--log-level")
    add_zenoh_options(p, "endpoint to listen on (default tcp/127.0.0.1:0)")
    return p


async def run(args: argparse.Namespace) -> int:
    scenario_name = pick(args.scenario, "SWARM_SCENARIO", None)
    if scenario_name is None:
        raise SwarmError("give a scenario (positional SCENARIO or SWARM_SCENARIO)")
    scenario = load_scenario(scenario_name)
    agent_id = pick(args.id, "SWARM_ID", None, int)
    if agent_id is None:
        raise SwarmError("give the robot's id with --id (or SWARM_ID)")
    if not 1 <= agent_id <= scenario.size:
        raise SwarmError(f"--id {agent_id} is outside the scenario's robots 1..{scenario.size}")
    formation = pick(args.formation, "SWARM_FORMATION", scenario.formation)
    pose = None
    raw_pose = pick(args.pose, "SWARM_POSE", None)
    if raw_pose:
        try:
            x, y, th = (float(v) for v in str(raw_pose).split(","))
        except ValueError as exc:
            raise SwarmError(f"--pose {raw_pose!r} must be x,y,theta (three numbers)") from exc
        pose = (x, y, th)
    conf = session_config(args, [DEFAULT_SUPERVISOR_ENDPOINT], ["tcp/127.0.0.1:0"])
    session = open_session(conf)
    try:
        agent = Agent(
            agent_id,
            formation,
            session,
            scenario=scenario,
            max_age_s=pick(args.max_age, "SWARM_MAX_AGE", 0.25, float),
            allow=tuple(args.allow or pick(None, "SWARM_ALLOW", "", str).split()),
            pose=pose,
            period_s=pick(args.dt, "SWARM_DT", None, float),
        )
        install_stop_handlers(asyncio.get_running_loop(), agent.stop.set)
        await agent.run(pick(args.reference_timeout, "SWARM_REFERENCE_TIMEOUT", 60.0, float))
    finally:
        session.close()
    return 0


def main(argv: Sequence[str] | None = None, args: argparse.Namespace | None = None) -> int:
    args = args or build_parser().parse_args(argv)
    setup_logging(args.log_level)
    try:
        return asyncio.run(run(args))
    except AgentRefused as exc:
        print(f"swarm agent: refused: {exc}", file=sys.stderr)
        return 3
    except SwarmError as exc:
        print(f"swarm agent: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
