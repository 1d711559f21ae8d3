"""Wiring shared by the processes: flags made from the settings model, logging, signals, exit codes.

A process declares which settings it reads (`add_flags`); argparse only collects the flags that
were given, as strings, and `swarm.settings.resolve` layers them over the environment and the
scenario and validates everything in one place. `run_node` turns the errors into exit codes.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import re
import signal
import sys
import tempfile
from collections.abc import Callable, Coroutine, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, get_args, get_origin

import zenoh

from swarm.exceptions import SwarmError
from swarm.runtime.bus.zenoh_bus import DEFAULT_SUPERVISOR_ENDPOINT, zenoh_config
from swarm.settings import ENV_PREFIX, Settings, SettingsError, env_of, flag_of, resolve

if TYPE_CHECKING:
    from swarm.runtime.bus import Bus
    from swarm.runtime.node.agent import AgentOptions

#: argparse details of the fields that are not one plain value.
_ARGPARSE: dict[str, dict[str, Any]] = {
    "scenario": {"nargs": "?", "metavar": "SCENARIO"},
    "allow": {"nargs": "*", "metavar": "CONDITION"},
    "connect": {"action": "append", "metavar": "ENDPOINT"},
    "listen": {"action": "append", "metavar": "ENDPOINT"},
    "pose": {"metavar": "X,Y,THETA"},
    "agents": {"metavar": "IDS"},
    "save": {"metavar": "FILE.rrd"},
    "cell": {"metavar": "M"},
    "zenoh_config": {"metavar": "FILE.json5"},
}

Parser = argparse.ArgumentParser | argparse._ArgumentGroup


def add_flags(p: Parser, *names: str, **helps: str) -> None:
    """Flags (and the positional SCENARIO) for these settings; `helps` replaces a field's help."""
    for name in names:
        field = Settings.model_fields[name]
        text = helps.get(name) or field.description or ""
        default = field.default
        shown = "" if default in (None, False, ()) or field.is_required() else f"; default {default}"
        kw: dict[str, Any] = {"default": argparse.SUPPRESS, "help": f"{text} (env {env_of(name)}{shown})"}
        if field.annotation is bool:
            kw["action"] = "store_true"
        choices = [get_args(a) for a in (field.annotation, *get_args(field.annotation)) if get_origin(a) is Literal]
        if choices:
            kw["metavar"] = "{" + ",".join(choices[0]) + "}"
        kw.update(_ARGPARSE.get(name, {}))
        if name == "scenario":
            p.add_argument("scenario", **kw)
        else:
            p.add_argument(flag_of(name), dest=name, **kw)


def add_zenoh_flags(p: argparse.ArgumentParser, listen_help: str = "") -> None:
    g = p.add_argument_group("Zenoh (default: swarm's peer config, loopback only, no multicast)")
    add_flags(g, "zenoh_config", "connect", "listen", "zenoh_mode", **({"listen": listen_help} if listen_help else {}))


@dataclass(frozen=True)
class Role:
    connect: tuple[str, ...]
    listen: tuple[str, ...] | None
    mode: str | None = None


#: Default endpoints by process: agents (and hosts, dashboards) reach the supervisor's endpoint
#: from an ephemeral loopback port; tools (perturb, retune) only connect.
ROLES = {
    "agent": Role((DEFAULT_SUPERVISOR_ENDPOINT,), ("tcp/127.0.0.1:0",)),
    "supervisor": Role((), (DEFAULT_SUPERVISOR_ENDPOINT,)),
    "router": Role((), ("tcp/0.0.0.0:7447",), "router"),
    "tool": Role((DEFAULT_SUPERVISOR_ENDPOINT,), ()),
}


def zenoh_conf(settings: Settings, role: str) -> zenoh.Config:
    """The Zenoh config of a process in `role` (see ROLES); a config file keeps its own endpoints
    unless --connect / --listen (SWARM_CONNECT / SWARM_LISTEN) override them."""
    r = ROLES[role]
    connect = settings.connect or (() if settings.zenoh_config else r.connect)
    listen = settings.listen if settings.listen is not None else (None if settings.zenoh_config else r.listen)
    try:
        return zenoh_config(settings.zenoh_config, connect, listen, settings.zenoh_mode or r.mode)
    except (OSError, ValueError) as exc:
        raise SettingsError(f"--zenoh-config: {exc}") from None


def as_swarm_error(exc: BaseException) -> SwarmError | None:
    """Zenoh's refusals (a port in use, an endpoint that does not parse) as one-line SwarmErrors."""
    if isinstance(exc, SwarmError):
        return exc
    if isinstance(exc, zenoh.ZError):
        return SwarmError("Zenoh: " + re.sub(r" at \S+\.rs:\d+\.?", "", str(exc)))
    return None


def one_line(error: BaseException) -> str:
    """An error's message as one line (a scenario's may list several fields); a condition's
    listing keeps its lines, which each name a failing condition with its numbers."""
    from swarm.exceptions import ConditionError

    text = str(error)
    return text if isinstance(error, ConditionError) else "; ".join(t.strip() for t in text.splitlines() if t.strip())


#: What makes a directory hold a run (results, or a recording stream).
RUN_FILES = ("summary.json", "trajectory.csv", "stream")


def prepare_out(out: Path, *, force: bool, flag: str = "--out") -> None:
    """Make the results directory `out`, refusing (one SettingsError line) one that holds a run
    unless `force`, and one that cannot be created or written to."""
    held = [name for name in RUN_FILES if (out / name).exists()]
    if held and not force:
        raise SettingsError(
            f"{flag} {out} already holds a run ({', '.join(held)}): give another directory, or --force to write over it"
        )
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".swarm-write-test-"):
            pass
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise SettingsError(f"{flag} {out} is not a directory swarm can write to ({why})") from None


def settings_from(args: argparse.Namespace) -> Settings:
    """The settings of a parsed command line (the flags given: absent or None), the environment and
    the scenario."""
    return resolve({k: v for k, v in vars(args).items() if k in Settings.model_fields and v is not None})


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
        return 130
    except Exception as exc:
        for kind, (code, label) in (refusals or {}).items():
            if isinstance(exc, kind):
                print(f"{prog}: {label}{one_line(exc)}", file=sys.stderr)
                return code
        error = as_swarm_error(exc)
        if error is None:
            raise
        print(f"{prog}: {one_line(error)}", file=sys.stderr)
        return 2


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


async def run_robots(bus: Bus, formation: str, ids: list[int], options: AgentOptions) -> None:
    """Robots `ids` until the supervisor (or SIGINT/SIGTERM) says stop."""
    from swarm.runtime.node.agent import run_agents

    stop = asyncio.Event()
    with stop_signals(stop.set):
        await run_agents(bus, formation, ids, options, stop)


# ---- for agents/dashboard.py until it reads Settings itself (then remove)


def add_zenoh_options(p: argparse.ArgumentParser, listen_help: str) -> None:
    add_zenoh_flags(p, listen_help)


def pick(cli: Any, env: str, fallback: Any, cast: Callable[[str], Any] = str) -> Any:
    """Deprecated: read Settings instead. The flag if given, else the setting (environment, scenario)."""
    if cli is not None:
        return cli
    name = env.removeprefix(ENV_PREFIX).lower()
    value = getattr(resolve({}), name, None) if name in Settings.model_fields else None
    return fallback if value is None else value


def session_config(args: argparse.Namespace, default_connect: Sequence[str], default_listen: Any) -> zenoh.Config:
    """Deprecated: `zenoh_conf(settings_from(args), "agent")`."""
    return zenoh_conf(settings_from(args), "agent")
