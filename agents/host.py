"""Many robots in one OS process: `swarm host --agents 1-50 [SCENARIO]`.

Each robot keeps its own plant, key, publications, liveliness token and neighbour set; they share
the process's Zenoh session and reach each other (and robots in other processes) only through
Zenoh, exactly as separate processes do.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from swarm.cli.flags import add_robot_flags
from swarm.cli.process import run_robots_process


def build_parser(p: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = p or argparse.ArgumentParser(prog="swarm host", description="Run several robots in one process.")
    add_robot_flags(p, several=True)
    return p


def main(argv: Sequence[str] | None = None, args: argparse.Namespace | None = None) -> int:
    return run_robots_process("swarm host", args or build_parser().parse_args(argv), several=True)


if __name__ == "__main__":
    raise SystemExit(main())
