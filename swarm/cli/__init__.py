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
    "laws of the thesis' Chapters 3, 4 and 5 and Chapter 6's scenarios and comparisons, or your own law "
    "and plant (plug-ins: docs/api.md), simulated centrally or run as a formation of processes over Zenoh."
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


class CommandParser(argparse.ArgumentParser):
    """A subcommand's parser: an argument it does not know is its error, shown with its own usage.
    (argparse hands a subcommand's unknown arguments up to `swarm`, whose usage names none of them.)"""

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        parsed, extras = super().parse_known_args(args, namespace)
        if extras:
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return parsed, extras


def version() -> str:
    """The installed distribution's version (importlib.metadata), else the package's own."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("swarm")
    except PackageNotFoundError:
        from swarm import __version__

        return __version__


EPILOG = (
    "`swarm COMMAND --help` lists a command's options. Results go to --out, by default "
    "runs/<scenario>-<mode> (the latest run of that scenario and mode, replaced by the next)."
)


def build_parser() -> argparse.ArgumentParser:
    from swarm.cli import compare, live, offline

    p = argparse.ArgumentParser(prog="swarm", description=DESCRIPTION, epilog=EPILOG)
    p.add_argument("--version", action="version", version=f"swarm {version()}")
    sub = p.add_subparsers(
        dest="command", required=True, metavar="COMMAND", title="commands", parser_class=CommandParser
    )
    offline.add_commands(sub)
    compare.add_commands(sub)
    live.add_commands(sub)
    import_module("swarm.cli.replay").add_commands(sub)
    for name, (module, text) in NODES.items():
        sp = sub.add_parser(name, help=text, description=text[0].upper() + text[1:] + ".")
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


__all__ = ["CommandParser", "build_parser", "main", "version"]
