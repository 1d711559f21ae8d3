"""`swarm.simulate`, `swarm.launch` and `swarm.launch_async`: the functions `swarm simulate` and
`swarm launch` call (swarm/cli/offline.py, swarm/cli/live.py)."""

from __future__ import annotations

import asyncio
import functools
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

from swarm.api.launching import RestartPolicy, launch_plan, prepare_launch
from swarm.api.run import Run, load_run, refuse_held, temporary_dir
from swarm.api.scenarios import load_scenario
from swarm.exceptions import SwarmError
from swarm.scenario import Scenario

SimMode = Literal["discrete", "continuous"]
LaunchMode = Literal["lockstep", "realtime"]


def _scenario(scenario: Scenario | str | Path) -> Scenario:
    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


def simulate(scenario: Scenario | str | Path, mode: SimMode = "discrete", *, allow: Sequence[str] = ()) -> Run:
    """Run the scenario in the centralised simulator (swarm/sim): "discrete" (zero-order hold at the
    scenario's dt, what agents do) or "continuous" (the closed loop integrated, sampled every dt).

    The theorems' conditions are checked first (swarm/scenario/conditions.py): one that fails
    raises ConditionError unless the scenario or `allow` allows it (ids as printed; "all").
    """
    from swarm.results import summarise
    from swarm.scenario.conditions import enforce
    from swarm.sim import simulate as run_simulator

    if mode not in ("discrete", "continuous"):
        raise SwarmError(f"mode={mode!r}: the simulator runs 'discrete' or 'continuous' (launch runs the others)")
    s = _scenario(scenario)
    violations = enforce(s, tuple(allow))
    raw = run_simulator(s, mode)
    return Run(raw, s, summarise(raw, s, mode, violations))


def launch(
    scenario: Scenario | str | Path,
    mode: LaunchMode = "lockstep",
    *,
    hosts: int = 0,
    dashboard: bool | str | Path = False,
    out: str | Path | None = None,
    overwrite: bool = False,
    period_s: float | None = None,
    allow: Sequence[str] = (),
    aligned: bool = False,
    restart: RestartPolicy = "on-failure",
    max_restarts: int = 5,
    check_resources: bool = True,
    status: bool = False,
) -> Run:
    """Run the scenario as a formation of processes on this host, as `swarm launch` does, and
    block until it ends: the supervisor, the robots (one process each, or `hosts` processes
    sharing them), and with `dashboard` the Rerun dashboard recording to out/dashboard.rrd (or to
    the .rrd path given).

    mode "lockstep" ticks at the scenario's dt (or period_s) and equals the discrete simulation;
    "realtime" runs on the mission clock (period_s default 20 ms, 50 ms over 200 robots). `out`
    is the results directory (default: a new temporary one; run.path says where); one that holds
    a run is refused unless `overwrite`. `check_resources` refuses, before anything starts, more
    processes than this machine's cores and memory hold. Returns the run read back from `out`,
    with `run.launch` (exit code, failures, notes) and `run.outcome`; raises SwarmError if the
    launch left no results.
    """
    from swarm.runtime.launch import launcher

    s = _scenario(scenario)
    out_dir = Path(out) if out is not None else temporary_dir(s, mode)
    refuse_held(out_dir, overwrite)
    save = None if dashboard is False else out_dir / "dashboard.rrd" if dashboard is True else Path(dashboard)
    plan = launch_plan(
        s,
        mode,
        out_dir,
        period_s=period_s,
        allow=tuple(allow),
        hosts=hosts,
        spread=not aligned,
        dashboard=None if save is None else ["--save", str(save)],
        restart=restart,
        max_restarts=max_restarts,
    )
    prepare_launch(plan, check=check_resources, overwrite=True)
    result = launcher.launch(plan, status=status)
    if result.summary is None:
        why = "; ".join(result.failures) or "no summary.json"
        raise SwarmError(f"the launch of {s.name!r} left no results in {out_dir}/ ({why}); logs in {out_dir}/logs/")
    run = load_run(out_dir)
    run.launch = result
    return run


async def launch_async(
    scenario: Scenario | str | Path,
    mode: LaunchMode = "lockstep",
    *,
    hosts: int = 0,
    dashboard: bool | str | Path = False,
    out: str | Path | None = None,
    overwrite: bool = False,
    period_s: float | None = None,
    allow: Sequence[str] = (),
    aligned: bool = False,
    restart: RestartPolicy = "on-failure",
    max_restarts: int = 5,
    check_resources: bool = True,
) -> Run:
    """`launch` for a running event loop (a notebook's: ``run = await swarm.launch_async(...)``):
    the blocking launch runs in a worker thread, the loop goes on. Cancelling the await does not
    stop the processes: the run goes on to its end (keep `duration_s` short, or use `launch`,
    which Ctrl-C or a kernel interrupt stops, its results written)."""
    call = functools.partial(
        launch,
        scenario,
        mode,
        hosts=hosts,
        dashboard=dashboard,
        out=out,
        overwrite=overwrite,
        period_s=period_s,
        allow=allow,
        aligned=aligned,
        restart=restart,
        max_restarts=max_restarts,
        check_resources=check_resources,
    )
    return await asyncio.get_running_loop().run_in_executor(None, call)
