"""A Zenoh router as a swarm process: `swarm router` (no zenohd needed).

Default: listen on tcp/0.0.0.0:7447 with multicast scouting disabled (deploy/zenoh/router.json5).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Sequence

from agents.common import add_zenoh_options, pick, session_config, setup_logging
from swarm.runtime.transport import open_session

DEFAULT_LISTEN = "tcp/0.0.0.0:7447"


def build_parser(p: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = p or argparse.ArgumentParser(prog="swarm router", description="Run a Zenoh router for a formation.")
    p.add_argument("--log-level")
    add_zenoh_options(p, "endpoint to listen on (default tcp/0.0.0.0:7447)")
    return p


def main(argv: Sequence[str] | None = None, args: argparse.Namespace | None = None) -> int:
    args = args or build_parser().parse_args(argv)
    setup_logging(args.log_level)
    args.zenoh_mode = args.zenoh_mode or "router"
    # Without a config file: swarm's embedded one (no multicast) in router mode on DEFAULT_LISTEN.
    default_listen = None if pick(args.zenoh_config, "SWARM_ZENOH_CONFIG", None) else [DEFAULT_LISTEN]
    conf = session_config(args, [], default_listen)
    session = open_session(conf)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    print(f"swarm router: running as {session.zid()}", flush=True)
    try:
        while not stop.wait(0.5):
            pass
    finally:
        session.close()
    print("swarm router: stopped", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
