"""Commands on a formation of processes: launch one on this host, perturb or retune a running one."""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from pathlib import Path
from typing import Any

from swarm.cli.flags import add_flags, add_zenoh_flags, prepare_out, settings_from, zenoh_conf
from swarm.cli.offline import table
from swarm.exceptions import ScenarioError, SwarmError
from swarm.runtime.protocol.formation import runtime_refusal
from swarm.setting_types import flag_of
from swarm.settings import Settings

#: Settings a launch hands on to its children when they were set (by a flag or SWARM_*), since the
#: children start without SWARM_* variables: every option is on their command lines.
FORWARD = {
    "supervisor": ("join_timeout", "log_level"),
    "agent": (
        *("max_age", "reference_timeout", "max_perturbation", "supervisor_grace", "orphan_timeout", "log_level"),
    ),
}
#: The files of an earlier run that a launch over it (--force, or the default directory) removes first.
OLD_RUN = ("summary.json", "trajectory.csv", "events.jsonl", "neighbours.csv", "scenario.json", "launcher.json")


def forwarded(settings: Settings, child: str) -> tuple[str, ...]:
    return tuple(
        a
        for name in FORWARD[child]
        if name in settings.model_fields_set
        for a in (flag_of(name), str(getattr(settings, name)))
    )


def clear_run(out: Path) -> list[str]:
    """Remove an earlier run's results and stream segments from `out`; the names removed."""
    gone = []
    for name in OLD_RUN:
        if (out / name).is_file():
            (out / name).unlink()
            gone.append(name)
    for seg in sorted((out / "stream").glob("segment-*.msgpack")) if (out / "stream").is_dir() else []:
        seg.unlink()
        gone.append(f"stream/{seg.name}")
    return gone


def cmd_launch(args: argparse.Namespace) -> int:
    from swarm.runtime.launch.launcher import launch
    from swarm.runtime.launch.plan import Plan
    from swarm.runtime.launch.resources import check_resources

    settings = settings_from(args)
    s = settings.run_scenario()
    period = settings.period_s(s)
    default_out = settings.out is None
    out = settings.out or Path("runs") / f"{s.name}-{settings.mode}"
    dashboard: list[str] | None = None
    if settings.dashboard or settings.save or settings.serve or settings.spawn:
        dashboard = ["--save", str(settings.save or out / "dashboard.rrd")]
        dashboard += ["--serve"] * settings.serve + ["--spawn"] * settings.spawn
    plan = Plan(
        out / "scenario.input.json",
        s,
        settings.mode,
        period,
        out,
        allow=settings.allow,
        hosts=settings.hosts,
        spread=not settings.aligned,
        dashboard=dashboard,
        connect=settings.connect,
        supervisor_args=forwarded(settings, "supervisor"),
        agent_args=forwarded(settings, "agent"),
        restart=settings.restart,
        max_restarts=settings.max_restarts,
    )
    if not settings.force:
        check_resources(plan)  # refuse here, before any process starts (and before the conditions' sampling)
    settings.violations(s, period)
    if why := runtime_refusal(s):
        raise ScenarioError(why)
    # The default directory is the latest run of this scenario and mode: replaced, and said so.
    prepare_out(out, force=settings.force or default_out)
    replaced = clear_run(out)
    if replaced:
        print(f"swarm launch: replacing the earlier run in {out}/" + (" (--out keeps runs apart)" * default_out))
    scenario_file = plan.scenario_file
    scenario_file.write_text(s.model_dump_json(indent=2))
    print(f"swarm launch: {s.name}, {s.size} agents, {settings.mode}, period {period * 1e3:g} ms -> {out}/")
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
    missing = [flag_of(n) for n in ("agent", "dx", "dy") if getattr(settings, n) is None]
    if missing:
        raise SwarmError(f"perturb needs {', '.join(missing)}")
    agent, dx, dy = settings.agent, settings.dx, settings.dy
    assert agent is not None and dx is not None and dy is not None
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


def add_commands(sub: Any) -> None:
    sp = sub.add_parser("launch", help="start the supervisor and every agent on this host")
    add_flags(
        sp,
        "scenario",
        "n",
        "formation",
        "mode",
        "duration",
        "dt",
        "law",
        "normaliser",
        "allow",
        "quiet",
        "hosts",
        "cell",
        "aligned",
    )
    add_flags(sp, "out", out="results directory (default runs/<scenario>-<mode>)")
    add_flags(sp, "join_timeout", "max_age", "reference_timeout", "log_level")
    add_flags(sp, "restart", "max_restarts", "force", "max_perturbation", "supervisor_grace", "orphan_timeout")
    add_flags(sp, "dashboard", "save", "serve", "spawn")
    add_flags(sp, "connect", connect="endpoints the supervisor and dashboard also connect to (an observer)")
    sp.set_defaults(func=cmd_launch)

    sp = sub.add_parser("perturb", help="displace a robot of a running formation now")
    add_flags(sp, "agent", "dx", "dy", "timeout")
    add_flags(sp, "formation", formation="formation name (default: SWARM_SCENARIO's, else the demo's: demo)")
    add_zenoh_flags(sp)
    sp.set_defaults(func=cmd_perturb)

    sp = sub.add_parser("retune", help="change a running formation's reference, law or gains")
    sp.add_argument("scenario", help="scenario whose reference, law, gains and graph to put in force")
    add_flags(sp, "formation", "timeout")
    add_zenoh_flags(sp)
    sp.set_defaults(func=cmd_retune)
