"""The plan of a launch and what is done before its first process starts: the one path of
`swarm launch` (swarm/cli/live.py) and `swarm.launch`."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from swarm.exceptions import ScenarioError
from swarm.runtime.launch.plan import MAX_RESTARTS, Plan
from swarm.scenario import Scenario

RestartPolicy = Literal["on-failure", "never"]

#: The files of an earlier run that a launch over it (--force, or the default directory) removes first.
OLD_RUN = ("summary.json", "trajectory.csv", "events.jsonl", "neighbours.csv", "scenario.json", "launcher.json")


def default_period_s(s: Scenario, mode: str) -> float:
    """The lockstep tick (the scenario's dt) or the realtime loop period (swarm.settings's defaults)."""
    from swarm.settings import LARGE_FORMATION, LARGE_PERIOD_S, REALTIME_PERIOD_S

    if mode == "lockstep":
        return s.dt_s
    return LARGE_PERIOD_S if s.size > LARGE_FORMATION else REALTIME_PERIOD_S


def launch_plan(
    s: Scenario,
    mode: str,
    out: Path,
    *,
    period_s: float | None = None,
    allow: tuple[str, ...] = (),
    hosts: int = 0,
    spread: bool = True,
    dashboard: list[str] | None = None,
    connect: tuple[str, ...] = (),
    supervisor_args: tuple[str, ...] = (),
    agent_args: tuple[str, ...] = (),
    restart: str = "on-failure",
    max_restarts: int = MAX_RESTARTS,
) -> Plan:
    """What to start (swarm/runtime/launch/plan.py): the scenario written to out/scenario.input.json,
    the supervisor, a dashboard with its own flags `dashboard` (None: none), the robots' processes."""
    if mode not in ("lockstep", "realtime"):
        raise ScenarioError(f"mode={mode!r}: a launch runs 'lockstep' or 'realtime' (simulate runs the others)")
    return Plan(
        out / "scenario.input.json",
        s,
        mode,
        default_period_s(s, mode) if period_s is None else period_s,
        out,
        allow=allow,
        hosts=hosts,
        spread=spread,
        dashboard=dashboard,
        connect=connect,
        supervisor_args=supervisor_args,
        agent_args=agent_args,
        restart=restart,
        max_restarts=max_restarts,
    )


def prepare_launch(plan: Plan, *, check: bool, overwrite: bool) -> list[str]:
    """Everything before the first process starts, each refusal one line: the machine's resources
    (with `check`), the theorems' conditions at the plan's period, what the runtime cannot run;
    then the results directory (one that holds a run is refused unless `overwrite`; an earlier
    run's files are removed) and the scenario file. Returns the names of the files removed."""
    from swarm.cli.flags import prepare_out
    from swarm.runtime.launch.resources import check_resources
    from swarm.runtime.protocol.formation import runtime_refusal
    from swarm.scenario.conditions import enforce

    s = plan.scenario
    if check:
        check_resources(plan)  # refuse here, before any process starts (and before the conditions' sampling)
    enforce(s if s.dt_s == plan.period_s else s.replace(dt_s=plan.period_s), plan.allow)
    if why := runtime_refusal(s):
        raise ScenarioError(why)
    prepare_out(plan.out_dir, force=overwrite)
    replaced = clear_run(plan.out_dir)
    plan.scenario_file.write_text(s.model_dump_json(indent=2))
    return replaced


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
