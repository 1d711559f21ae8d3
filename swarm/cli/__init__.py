"""The `swarm` command line: wiring only; the work is in the library.

Offline commands (simulate, compare-*, report, bench, scenarios) are in offline.py, the ones
that act on a running formation (launch, perturb, retune) in live.py; the processes (agent,
host, supervisor, router, dashboard) bring their own parsers from agents/. Options that every
process shares are fields of swarm.settings.Settings: flags over SWARM_* over the scenario.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from importlib import import_module

DESCRIPTION = (
    "Formation control of nonholonomic mobile robots (kinematic and dynamic unicycles, car-likes): the "
    "thesis' Chapter 3, 4 and 5 laws and Chapter 6's scenarios and comparisons, simulated centrally or "
    "run as a formation of processes over Zenoh."
)
#: Subcommands run by a process of agents/: name -> (module, help).
NODES = {
    "agent": ("agents.robot", "run one robot agent process"),
    "host": ("agents.host", "run several robot agents in one process"),
    "supervisor": ("agents.supervisor", "run the supervisor (virtual centre, clock, recorder)"),
    "router": ("agents.router", "run a Zenoh router (for multi-host deployments)"),
    "dashboard": ("agents.dashboard", "live Rerun dashboard of a running formation"),
}


def _node(module: str) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        main: Callable[..., int] = import_module(module).main
        return main(args=args)

    return run


def build_parser() -> argparse.ArgumentParser:
    from swarm.cli import compare, live, offline

    p = argparse.ArgumentParser(prog="swarm", description=DESCRIPTION)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    offline.add_commands(sub)
    compare.add_commands(sub)
    live.add_commands(sub)
    for name, (module, text) in NODES.items():
        sp = sub.add_parser(name, help=text)
        import_module(module).build_parser(sp)
        sp.set_defaults(func=_node(module))
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except KeyboardInterrupt:
        return 130
    except MemoryError as exc:  # e.g. a --duration so long that checking the run does not fit
        print(f"swarm: out of memory ({exc or 'MemoryError'}): a shorter --duration or fewer robots", file=sys.stderr)
        return 2
    except Exception as exc:
        from swarm.cli.errors import exit_on_error

        return exit_on_error("swarm", exc)


__all__ = ["build_parser", "main"]
