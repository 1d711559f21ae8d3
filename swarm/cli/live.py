"""Commands on a formation of processes: launch one on this host, perturb or retune a running one,
recover the results of one whose supervisor died."""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from pathlib import Path
from typing import Any

from swarm.cli.flags import OUT_RULE, add_flags, add_zenoh_flags, check_run_dir, default_out, settings_from, zenoh_conf
from swarm.cli.offline import table
from swarm.exceptions import SwarmError
from swarm.setting_types import flag_of
from swarm.settings import Settings

#: Settings a launch hands on to its children when they were set (by a flag or SWARM_*), since the
#: children start without SWARM_* variables: every option is on their command lines.
FORWARD = {
    "supervisor": ("join_timeout", "log_level"),
    "agent": (
        *("max_age", "reference_timeout", "max_perturbation", "supervisor_grace", "orphan_timeout", "log_level"),
    ),
    "dashboard": ("bind", "grpc_port", "web_port"),  # where --serve serves
}

#: Where every child listens with a --zenoh-config of the launch's: an ephemeral loopback port (a
#: config's own listen endpoints, e.g. a router's tcp/0.0.0.0:7447, would be taken by the first child).
CHILD_LISTEN = "tcp/127.0.0.1:0"


def forwarded(settings: Settings, child: str) -> tuple[str, ...]:
    return tuple(
        a
        for name in FORWARD[child]
        if name in settings.model_fields_set
        for a in (flag_of(name), str(getattr(settings, name)))
    )


def zenoh_forwarded(settings: Settings) -> tuple[str, ...]:
    """A launch's --zenoh-config for every child (checked here, before anything starts): the file's
    settings (timeouts, TLS, ...) with the launch's own endpoints."""
    if settings.zenoh_config is None:
        return ()
    zenoh_conf(settings, "agent")  # a file that does not parse is refused in one line
    return ("--zenoh-config", str(settings.zenoh_config.resolve()))


def dashboard_args(settings: Settings, out: Path, zenoh: tuple[str, ...]) -> list[str] | None:
    """The dashboard's flags (None: no dashboard): it records to OUT/dashboard.rrd unless --save."""
    if not (settings.dashboard or settings.save or settings.serve or settings.spawn):
        return None
    args = ["--save", str(settings.save or out / "dashboard.rrd")]
    args += ["--serve"] * settings.serve + ["--spawn"] * settings.spawn
    args += forwarded(settings, "dashboard")
    return args + ([*zenoh, "--listen", CHILD_LISTEN] if zenoh else [])


def viewer_url(settings: Settings) -> str:
    """The web viewer's address of a dashboard that serves (agents/dashboard.py prints the same)."""
    grpc = f"rerun+http://{settings.bind}:{settings.grpc_port}/proxy"
    return f"http://{settings.bind}:{settings.web_port}/?url={grpc}"


def cmd_launch(args: argparse.Namespace) -> int:
    from swarm.api.launching import launch_plan, prepare_launch
    from swarm.runtime.launch.launcher import launch

    settings = settings_from(args)
    s = settings.run_scenario()
    period = settings.period_s(s)
    by_default = settings.out is None
    out = settings.out or default_out(s.name, settings.mode)
    zenoh = zenoh_forwarded(settings)
    dashboard = dashboard_args(settings, out, zenoh)
    plan = launch_plan(  # the plan swarm.launch makes
        s,
        settings.mode,
        out,
        period_s=period,
        allow=settings.allow,
        hosts=settings.hosts,
        spread=not settings.aligned,
        dashboard=dashboard,
        connect=settings.connect,
        supervisor_args=(*forwarded(settings, "supervisor"), *zenoh),
        agent_args=(*forwarded(settings, "agent"), *zenoh, *(("--listen", CHILD_LISTEN) if zenoh else ())),
        restart=settings.restart,
        max_restarts=settings.max_restarts,
    )
    # The default directory is the latest run of this scenario and mode: replaced, and said so.
    replaced = prepare_launch(plan, check=not settings.force, overwrite=settings.force or by_default)
    if replaced:
        print(f"swarm launch: replacing the earlier run in {out}/" + (" (--out keeps runs apart)" * by_default))
    print(f"swarm launch: {s.name}, {s.size} agents, {settings.mode}, period {period * 1e3:g} ms -> {out}/")
    if settings.serve:
        print(f"swarm launch: web viewer: {viewer_url(settings)}")
    result = launch(plan, status=not settings.quiet)
    for note in result.notes:
        print(f"swarm launch: {note}")
    for f in result.failures:
        print(f"swarm launch: {f}", file=sys.stderr)
    if result.summary is not None and "metrics" in result.summary:
        print(table(result.summary))
    if result.summary is not None:
        print(f"swarm launch: {outcome_line(result.summary)}")
    print(f"swarm launch: results in {out}/ (trajectory.csv, summary.json, events.jsonl, logs/)")
    return result.returncode


def outcome_line(summary: dict[str, Any]) -> str:
    """How the run ended, by the supervisor's summary: the outcome, and who was away when."""
    runtime = summary.get("runtime") or {}
    said = f"run {runtime.get('stopped', '?')}"
    if runtime.get("reason"):
        said += f" ({runtime['reason']})"
    lost = runtime.get("lost") or []
    gaps = []
    for gap in lost[:8]:
        back = gap.get("back_t")
        span = f"{gap.get('left_t', 0.0):.2f} s to " + (f"{back:.2f} s" if back is not None else "the end")
        gaps.append(f"agent {gap.get('agent')} away {span} ({gap.get('gap_s', 0.0):.2f} s)")
    if gaps:
        said += ": " + "; ".join(gaps) + (f" and {len(lost) - 8} more" if len(lost) > 8 else "")
    return said


def cmd_perturb(args: argparse.Namespace) -> int:
    from swarm.runtime.bus.zenoh_bus import ZenohBus
    from swarm.runtime.supervisor.supervisor import request_perturbation

    settings = settings_from(args)
    agent, dx, dy = settings.agent, settings.dx or 0.0, settings.dy or 0.0
    if agent is None:
        raise SwarmError("perturb needs --agent: the robot to displace (and --dx and/or --dy, in metres)")
    if settings.dx is None and settings.dy is None:
        raise SwarmError(f"perturb needs --dx and/or --dy: how far to displace agent {agent} [m] (each default 0)")
    with ZenohBus(zenoh_conf(settings, "tool")) as bus:
        ack = asyncio.run(request_perturbation(bus, settings.formation, agent, dx, dy, timeout_s=settings.timeout))
    if not ack.applied:
        print(f"swarm perturb: not applied: {ack.error}", file=sys.stderr)
        return 1
    print(
        f"agent {ack.agent} displaced by ({dx:g}, {dy:g}) m at t = {ack.t:.3f} s (tick {ack.tick}); "
        f"now at ({ack.x:.3f}, {ack.y:.3f})"
    )
    return 0


def cmd_retune(args: argparse.Namespace) -> int:
    from swarm.runtime.bus.zenoh_bus import ZenohBus
    from swarm.runtime.protocol.keys import Keys

    settings = settings_from(args)
    s, formation = settings.base_scenario, settings.formation
    with ZenohBus(zenoh_conf(settings, "tool")) as bus:
        request = bus.request(Keys(formation).set_reference, s.model_dump_json().encode(), settings.timeout)
        replies = asyncio.run(request)
    if not replies:
        print(f"swarm retune: no supervisor of formation {formation!r} answered", file=sys.stderr)
        return 1
    try:
        result: dict[str, Any] = json.loads(replies[0].payload)
    except ValueError:
        result = {"ok": False, "error": replies[0].payload.decode(errors="replace")}
    if not result.get("ok"):
        print(f"swarm retune: refused: {result.get('error')}", file=sys.stderr)
        return 1
    print(f"formation {formation}: reference and gains of {s.name!r} in force as revision {result['revision']}")
    return 0


def cmd_recover(args: argparse.Namespace) -> int:
    from swarm.runtime.recording.recovery import recover

    run_dir = check_run_dir(Path(args.run_dir), needs=())
    if not (run_dir / "stream").is_dir():
        raise SwarmError(
            f"{run_dir} holds no recording stream (stream/): only the --out of `swarm launch` or "
            "`swarm supervisor` has one (a simulated run needs no recovery)"
        )
    if (run_dir / "summary.json").exists() and not args.force:
        raise SwarmError(
            f"{run_dir} already holds the supervisor's results (summary.json): nothing to recover; "
            "--force rebuilds them from the stream all the same"
        )
    summary = recover(run_dir)
    if "metrics" in summary:
        print(table(summary))
    print(f"swarm recover: {outcome_line(summary)}")
    print(f"swarm recover: results rebuilt from {run_dir}/stream/ in {run_dir}/ (trajectory.csv, summary.json, ...)")
    return 0


def add_commands(sub: Any) -> None:
    sp = sub.add_parser(
        "launch",
        help="start the supervisor and every agent on this host",
        description="Start a formation on this host: the supervisor, the robots (a process each, or --hosts "
        "processes), and with --dashboard/--save/--serve/--spawn the Rerun dashboard; its exit code is the "
        "run's outcome (0 completed, 1 degraded, 2 aborted).",
    )
    add_flags(
        sp,
        "scenario",
        "n",
        "formation",
        "mode",
        "duration",
        "dt",
        "graph",
        "law",
        "normaliser",
        "allow",
        "quiet",
        "hosts",
        "cell",
        "aligned",
    )
    add_flags(sp, "out", out=f"results directory (default {OUT_RULE}, replaced by the next such run)")
    add_flags(sp, "join_timeout", "max_age", "reference_timeout", "log_level")
    add_flags(sp, "restart", "max_restarts", "force", "max_perturbation", "supervisor_grace", "orphan_timeout")
    add_flags(sp, "dashboard", "save", "serve", "spawn", "bind", "grpc_port", "web_port")
    add_flags(sp, "connect", connect="endpoints the supervisor and dashboard also connect to (an observer)")
    add_flags(
        sp,
        "zenoh_config",
        zenoh_config="JSON5 Zenoh config of every child (timeouts, TLS, ...); the launch keeps its own endpoints",
    )
    sp.set_defaults(func=cmd_launch)

    sp = sub.add_parser(
        "perturb",
        help="displace a robot of a running formation now",
        description="Displace a robot of a running formation by (--dx, --dy) metres now (the supervisor applies it).",
    )
    add_flags(sp, "agent", "dx", "dy", dx="displacement in x [m] (default 0)", dy="displacement in y [m] (default 0)")
    add_flags(sp, "timeout")
    add_flags(sp, "formation", formation="formation name (default: SWARM_SCENARIO's, else the demo's: demo)")
    add_zenoh_flags(sp)
    sp.set_defaults(func=cmd_perturb)

    sp = sub.add_parser(
        "retune",
        help="change a running formation's reference, law or gains",
        description="Put a scenario's reference, law, gains and graph in force in a running formation.",
    )
    sp.add_argument("scenario", help="scenario whose reference, law, gains and graph to put in force")
    add_flags(sp, "formation", "timeout")
    add_zenoh_flags(sp)
    sp.set_defaults(func=cmd_retune)

    sp = sub.add_parser(
        "recover",
        help="rebuild a run's results from its recording stream (after the supervisor died)",
        description="Rebuild the results (trajectory.csv, summary.json, events.jsonl, ...) of a launch whose "
        "supervisor died, from its recording stream OUT/stream/ (the run ends 'aborted', reason "
        "'supervisor died', unless the stream holds the supervisor's own end).",
    )
    sp.add_argument("run_dir", metavar="OUT", help="the run's results directory (the launch's or supervisor's --out)")
    sp.add_argument("--force", action="store_true", help="rebuild over the supervisor's own summary.json")
    sp.set_defaults(func=cmd_recover)
