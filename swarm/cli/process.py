"""What every swarm process does around its node: logging, SIGINT/SIGTERM, the event loop and
the exit codes; and the robots' options and run, shared by `swarm agent` and `swarm host`.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import signal
import sys
from collections.abc import Callable, Coroutine, Iterator, Mapping
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

import zenoh

from swarm.cli.errors import exit_on_error, one_line
from swarm.cli.flags import settings_from, zenoh_conf
from swarm.exceptions import SwarmError
from swarm.setting_types import env_of
from swarm.settings import Settings, resolve

if TYPE_CHECKING:
    from swarm.runtime.bus import Bus
    from swarm.runtime.node.agent import AgentOptions

#: The exit code of a process stopped by SIGINT (Ctrl-C).
INTERRUPTED = 130


def setup_logging(level: str | None = None) -> None:
    level = level or resolve({}).log_level
    logging.basicConfig(
        level=getattr(logging, level.upper(), logging.INFO),
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    zenoh.init_log_from_env_or("error")  # Zenoh's own log: RUST_LOG=zenoh=debug etc.


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def stop_signals(stop: Callable[[], None]) -> Iterator[None]:
    """SIGINT and SIGTERM call `stop` on the running event loop while the block runs; after it, the
    handlers from before the block are back.

    They must go before `asyncio.run` closes the loop: the loop closes its wake-up pipe first and
    drops its handlers after, and a signal in between (the launcher's SIGTERM to an agent that is
    already stopping) makes CPython print an OSError traceback for the closed pipe."""
    loop = asyncio.get_running_loop()
    before = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
    for sig in STOP_SIGNALS:
        loop.add_signal_handler(sig, stop)
    try:
        yield
    finally:
        for sig, handler in before.items():
            loop.remove_signal_handler(sig)  # the last one also unsets the wake-up fd
            if handler is not None:
                signal.signal(sig, handler)


def run_node(
    prog: str,
    args: argparse.Namespace,
    node: Callable[[Settings], Coroutine[Any, Any, int | None]],
    refusals: Mapping[type[BaseException], tuple[int, str]] | None = None,
) -> int:
    """Settings, logging, then the node on an event loop. Exit codes: the node's (0 if it returns
    none), 2 bad options (one line, no traceback), `refusals` {exception: (code, label)}, 130 interrupted."""
    try:
        settings = settings_from(args)
        setup_logging(settings.log_level)
        code = asyncio.run(node(settings))
        return code if code is not None else 0
    except KeyboardInterrupt:
        return INTERRUPTED
    except Exception as exc:
        for kind, (code, label) in (refusals or {}).items():
            if isinstance(exc, kind):
                print(f"{prog}: {label}{one_line(exc)}", file=sys.stderr)
                return code
        return exit_on_error(prog, exc)


def agent_options(settings: Settings, ids: list[int]) -> AgentOptions:
    """The AgentOptions of robots `ids` from the settings."""
    from swarm.runtime.node.agent import AgentOptions

    if settings.pose is not None and len(ids) > 1:
        raise SwarmError(f"--pose ({env_of('pose')}) is one robot's start pose; this process runs {len(ids)}")
    return AgentOptions(
        max_age_s=settings.max_age,
        phase=settings.phase,
        allow=settings.allow,
        period_s=settings.dt,
        pose=settings.pose,
        reference_timeout_s=settings.reference_timeout,
        max_perturbation_m=settings.max_perturbation,
        supervisor_grace_s=settings.supervisor_grace,
        orphan_timeout_s=settings.orphan_timeout,
    )


def run_robots_process(prog: str, args: argparse.Namespace, *, several: bool) -> int:
    """`swarm agent` (one robot, --id) or `swarm host` (several, --agents, `several`): the robots on
    one Zenoh session until the supervisor says stop. Exit 3 if they refuse to start."""
    from swarm.runtime.bus.zenoh_bus import ZenohBus
    from swarm.runtime.node.agent import AgentRefused

    async def node(settings: Settings) -> None:
        fallback = settings.run_scenario()
        ids = settings.robot_ids(fallback, several=several)
        options = agent_options(settings, ids)  # refused here, before a session opens
        with ZenohBus(zenoh_conf(settings, "agent")) as bus:
            await run_robots(bus, settings.formation, ids, options)

    return run_node(prog, args, node, {AgentRefused: (3, "refused: ")})


async def run_robots(bus: Bus, formation: str, ids: list[int], options: AgentOptions) -> None:
    """Robots `ids` until the supervisor (or SIGINT/SIGTERM) says stop."""
    from swarm.runtime.node.agent import run_agents

    stop = asyncio.Event()
    with stop_signals(stop.set):
        await run_agents(bus, formation, ids, options, stop)
