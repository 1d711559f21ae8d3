"""A Zenoh router as a swarm process: `swarm router` (no zenohd needed).

Default: router mode listening on tcp/0.0.0.0:7447 with swarm's config (no multicast scouting);
with --zenoh-config (e.g. deploy/zenoh/router.json5) the file's endpoints.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Sequence

from swarm.cli.errors import exit_on_error
from swarm.cli.flags import add_flags, add_zenoh_flags, settings_from, zenoh_conf
from swarm.cli.process import setup_logging
from swarm.runtime.bus.zenoh_bus import ZenohBus


def build_parser(p: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = p or argparse.ArgumentParser(prog="swarm router", description="Run a Zenoh router for a formation.")
    add_flags(p, "log_level")
    add_zenoh_flags(p, "endpoint to listen on (default tcp/0.0.0.0:7447)")
    return p


def main(argv: Sequence[str] | None = None, args: argparse.Namespace | None = None) -> int:
    args = args or build_parser().parse_args(argv)
    try:
        settings = settings_from(args)
        setup_logging(settings.log_level)
        bus = ZenohBus(zenoh_conf(settings, "router"))
    except Exception as exc:
        return exit_on_error("swarm router", exc)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with bus:
        print(f"swarm router: running as {bus.session.zid()}", flush=True)
        while not stop.wait(0.5):
            pass
    print("swarm router: stopped", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
