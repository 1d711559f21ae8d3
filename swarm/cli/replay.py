"""`swarm replay RUN [--save FILE.rrd]`: a recorded run in Rerun with the dashboard's layout
(swarm/io/replay.py)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from swarm.cli.errors import exit_on_error


def cmd_replay(args: argparse.Namespace) -> int:
    from swarm.io.replay import replay

    save = Path(args.save) if args.save else None
    try:
        done = replay(Path(args.run_dir), save=save, spawn=save is None or args.spawn)
    except Exception as exc:
        return exit_on_error("swarm replay", exc)
    where = f"written to {done.saved} (open it with `rerun {done.saved}`)" if done.saved else "sent to the viewer"
    print(
        f"swarm replay: {done.robots} robots, {done.samples} robot samples over {done.duration_s:g} s, "
        f"{len(done.rows)} entities: {where}"
    )
    return 0


def add_commands(sub: Any) -> None:
    sp = sub.add_parser(
        "replay",
        help="open a recorded run (simulate --out, launch --out) in Rerun, with the live dashboard's layout",
        description="Open a recorded run in the Rerun viewer with the live dashboard's layout; "
        "--save writes an .rrd file instead (no viewer, no display needed).",
    )
    sp.add_argument("run_dir", help="a results directory: the --out of `swarm simulate` or `swarm launch`")
    sp.add_argument("--save", metavar="FILE.rrd", help="write the recording to this file instead of opening a viewer")
    sp.add_argument("--spawn", action="store_true", help="with --save: open the viewer too")
    sp.set_defaults(func=cmd_replay)
