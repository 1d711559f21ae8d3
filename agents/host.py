"""Many robots in one OS process: `swarm host --agents 1-50 SCENARIO`.

Each robot is still its own asyncio Agent with its own plant, publications, liveliness token and
neighbour set; they share the process's Zenoh session, and talk to each other (and to robots in
other processes) only through Zenoh, exactly as separate processes do.
"""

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

log = logging.getLogger("swarm.host")


def parse_ids(text: str) -> list[int]:
    """'1-3,7,9-10' -> [1, 2, 3, 7, 9, 10]."""
    ids: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                a, b = (int(v) for v in part.split("-", 1))
                if b < a:
                    raise ValueError
                ids.extend(range(a, b + 1))
            elif part:
                ids.append(int(part))
    except ValueError as exc:
        raise SwarmError(f"--agents {text!r} must be ids and ranges like 1-50 or 1-3,7") from exc
    if len(set(ids)) != len(ids):
        raise SwarmError(f"--agents {text!r} names a robot twice")
    return ids


def build_parser(p: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = p or argparse.ArgumentParser(prog="swarm host", description="Run several robots in one process.")
    p.add_argument("scenario", nargs="?", help="scenario name or file (env SWARM_SCENARIO)")
    p.add_argument("--agents", required=True, help="robot ids, e.g. 1-50 or 1-3,7")
    p.add_argument("--formation", help="formation name (env SWARM_FORMATION; default: the scenario's)")
    p.add_argument("--max-age", type=float, help="neighbour data older than this is not used [s] (default 0.25)")
    p.add_argument("--dt", type=float, help="realtime loop period [s] (default: the supervisor's)")
    p.add_argument("--allow", nargs="*", metavar="CONDITION")
    p.add_argument("--reference-timeout", type=float, default=None)
    p.add_argument("--log-level")
    add_zenoh_options(p, "endpoint to listen on (default tcp/127.0.0.1:0)")
    return p


async def run(args: argparse.Namespace) -> int:
    name = pick(args.scenario, "SWARM_SCENARIO", None)
    if name is None:
        raise SwarmError("give a scenario (positional SCENARIO or SWARM_SCENARIO)")
    scenario = load_scenario(name)
    ids = parse_ids(args.agents)
    bad = [i for i in ids if not 1 <= i <= scenario.size]
    if bad:
        raise SwarmError(f"--agents names {bad}, outside the scenario's robots 1..{scenario.size}")
    formation = pick(args.formation, "SWARM_FORMATION", scenario.formation)
    session = open_session(session_config(args, [DEFAULT_SUPERVISOR_ENDPOINT], ["tcp/127.0.0.1:0"]))
    try:
        agents = [
            Agent(
                i,
                formation,
                session,
                scenario=scenario,
                max_age_s=pick(args.max_age, "SWARM_MAX_AGE", 0.25, float),
                allow=tuple(args.allow or ()),
                period_s=pick(args.dt, "SWARM_DT", None, float),
                queue_states=True,  # many agents, one interpreter: states wait inside Zenoh until the tick
            )
            for i in ids
        ]

        def stop_all() -> None:
            for a in agents:
                a.stop.set()

        install_stop_handlers(asyncio.get_running_loop(), stop_all)
        timeout = pick(args.reference_timeout, "SWARM_REFERENCE_TIMEOUT", 60.0, float)
        results = await asyncio.gather(*(a.run(timeout) for a in agents), return_exceptions=True)
        failed = [(a.id, r) for a, r in zip(agents, results, strict=True) if isinstance(r, BaseException)]
        for agent_id, exc in failed:
            print(f"swarm host: agent {agent_id}: {exc}", file=sys.stderr)
        if any(isinstance(r, AgentRefused) for _, r in failed):
            return 3
        return 1 if failed else 0
    finally:
        session.close()


def main(argv: Sequence[str] | None = None, args: argparse.Namespace | None = None) -> int:
    args = args or build_parser().parse_args(argv)
    setup_logging(args.log_level)
    try:
        return asyncio.run(run(args))
    except SwarmError as exc:
        print(f"swarm host: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
