"""Wiring shared by the processes: layered options, Zenoh sessions, signals, logging."""

from __future__ import annotations

import argparse
import asyncio
import logging
import os
import signal
import sys
from collections.abc import Callable
from typing import Any

import zenoh

from swarm.runtime.transport import zenoh_config


def pick(cli: Any, env: str, fallback: Any, cast: Callable[[str], Any] = str) -> Any:
    """CLI flag, else environment variable, else the scenario's (or built-in) value."""
    if cli is not None:
        return cli
    raw = os.environ.get(env)
    if raw is not None and raw != "":
        try:
            return cast(raw)
        except ValueError as exc:
            raise SystemExit(f"swarm: environment variable {env}={raw!r} is not valid: {exc}") from exc
    return fallback


def endpoints(cli: list[str] | None, env: str) -> list[str]:
    value = pick(",".join(cli) if cli else None, env, "")
    return [e.strip() for e in str(value).split(",") if e.strip()]


def add_zenoh_options(p: argparse.ArgumentParser, listen_help: str) -> None:
    g = p.add_argument_group("Zenoh (default: swarm's peer config, loopback only, no multicast)")
    g.add_argument("--zenoh-config", help="JSON5 Zenoh config file (env SWARM_ZENOH_CONFIG)")
    g.add_argument("--connect", action="append", metavar="ENDPOINT", help="endpoint to connect to (env SWARM_CONNECT)")
    g.add_argument("--listen", action="append", metavar="ENDPOINT", help=listen_help + " (env SWARM_LISTEN)")
    g.add_argument("--zenoh-mode", choices=("peer", "client", "router"), help="override the config's mode")


def session_config(args: argparse.Namespace, default_connect: list[str], default_listen: list[str] | None) -> Any:
    connect = endpoints(args.connect, "SWARM_CONNECT") or default_connect
    listen = endpoints(args.listen, "SWARM_LISTEN") or default_listen
    conf_file = pick(args.zenoh_config, "SWARM_ZENOH_CONFIG", None)
    if conf_file and not args.connect and not os.environ.get("SWARM_CONNECT"):
        connect = []  # a config file brings its own endpoints unless overridden
        listen = None if not (args.listen or os.environ.get("SWARM_LISTEN")) else listen
    return zenoh_config(conf_file, connect, listen, pick(args.zenoh_mode, "SWARM_ZENOH_MODE", None))


def setup_logging(level: str | None) -> None:
    logging.basicConfig(
        level=getattr(logging, str(pick(level, "SWARM_LOG_LEVEL", "INFO")).upper(), logging.INFO),
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    zenoh.init_log_from_env_or("error")  # Zenoh's own log: RUST_LOG=zenoh=debug etc.


def install_stop_handlers(loop: asyncio.AbstractEventLoop, stop: Callable[[], None]) -> None:
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop)
