"""Command-line flags made from the settings model, the settings of a parsed command line, the
Zenoh config of each kind of process, the results directory a command writes to (and its
default: OUT_RULE), and the figure options of the commands that draw.

A process declares which settings it reads (`add_flags`); argparse only collects the flags that
were given, as strings, and `swarm.settings.resolve` layers them over the environment and the
scenario and validates everything in one place.
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args, get_origin

import zenoh

from swarm.runtime.bus.zenoh_bus import DEFAULT_SUPERVISOR_ENDPOINT, zenoh_config
from swarm.setting_types import env_of, flag_of
from swarm.settings import Settings, SettingsError, resolve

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


def add_robot_flags(p: argparse.ArgumentParser, *, several: bool) -> None:
    """The flags of a robots' process: `swarm agent` (--id, --pose) or, `several`, `swarm host` (--agents)."""
    which, pose = (("agents",), ()) if several else (("id",), ("pose",))
    add_flags(p, "scenario", *which, "formation", "max_age", "dt", *pose, "allow", "reference_timeout", "log_level")
    add_flags(p, "max_perturbation", "supervisor_grace", "orphan_timeout", "phase")
    add_zenoh_flags(p, "endpoint to listen on (default tcp/127.0.0.1:0)")


def settings_from(args: argparse.Namespace) -> Settings:
    """The settings of a parsed command line (the flags given: absent or None), the environment and
    the scenario."""
    return resolve({k: v for k, v in vars(args).items() if k in Settings.model_fields and v is not None})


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


#: Where a command writes when --out is not given: one rule for every command (README, "Running").
OUT_RULE = "runs/<scenario>-<mode>"

#: The formats `--format` offers (swarm.io.plots.FIGURE_FORMATS: the same, tested).
FIGURE_FORMATS = ("png", "svg", "pdf")
DEFAULT_DPI = 110


def default_out(scenario: str, mode: str) -> Path:
    """The default results directory of a run of `scenario` in `mode` (OUT_RULE): runs/NAME-MODE,
    the latest run of that scenario and mode, replaced by the next (and said so)."""
    return Path("runs") / f"{scenario}-{mode}"


def _dpi(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a resolution: give a whole number of dots per inch, >= 1")
    return value


def add_figure_flags(p: argparse.ArgumentParser, what: str = "the figures") -> None:
    """--format {png,svg,pdf} and --dpi N of a command that writes figures."""
    p.add_argument(
        "--format",
        dest="figure_format",
        choices=FIGURE_FORMATS,
        default="png",
        help=f"file format of {what} (default png)",
    )
    p.add_argument(
        "--dpi", type=_dpi, default=DEFAULT_DPI, help=f"resolution of {what} [dots per inch] (default {DEFAULT_DPI})"
    )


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


#: The results a run directory holds that the commands reading one need.
RUN_RESULTS = ("trajectory.csv", "summary.json", "scenario.json")


def check_run_dir(run_dir: Path, needs: tuple[str, ...] = RUN_RESULTS) -> Path:
    """run_dir if it holds the files `needs`; else one SettingsError line saying what is missing."""
    made = "a run directory is the --out of `swarm simulate` or `swarm launch`"
    if not run_dir.is_dir():
        why = "it is a file" if run_dir.exists() else "it does not exist"
        raise SettingsError(f"{run_dir} is not a run directory: {why} ({made})")
    missing = [name for name in needs if not (run_dir / name).exists()]
    if missing:
        raise SettingsError(f"{run_dir} is not a run directory: {', '.join(missing)} missing ({made})")
    return run_dir
