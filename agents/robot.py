"""A robot agent process: `swarm agent --id I [SCENARIO]` (or python -m agents.robot).

The scenario is the fallback until the supervisor's reference arrives (and the robot's start
pose); the supervisor's reference decides the run.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from swarm.cli.flags import add_robot_flags
from swarm.cli.process import run_robots_process


def build_parser(p: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = p or argparse.ArgumentParser(prog="swarm agent", description="Run one robot of a formation.")
    add_robot_flags(p, several=False)
    return p


def main(argv: Sequence[str] | None = None, args: argparse.Namespace | None = None) -> int:
    return run_robots_process("swarm agent", args or build_parser().parse_args(argv), several=False)


if __name__ == "__main__":
    raise SystemExit(main())
