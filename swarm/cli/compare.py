"""`swarm compare SCENARIO`: the scenario under several controllers, side by side (swarm.io.compare).

Modes: discrete and continuous run the centralised simulator; lockstep launches each controller
as a formation of processes (`swarm launch FILE --mode lockstep`, one after another) and reads
its trajectory.csv back: bit-identical to discrete, and far slower.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from swarm.cli.flags import add_figure_flags, add_flags, default_out, prepare_out, settings_from
from swarm.core.run import Run
from swarm.exceptions import SwarmError
from swarm.scenario import Scenario

Runner = Callable[[Scenario, str], Run]


def run_from_results(run_dir: Path, s: Scenario) -> Run:
    """The Run recorded in a results directory (swarm.io.recorded), e.g. a lockstep launch's of
    scenario `s`. The csv holds the applied inputs; they stand for the commanded ones too."""
    from swarm.io.recorded import load_recorded

    recorded = load_recorded(run_dir)
    if recorded.run.q.shape[1] != s.size:
        raise SwarmError(f"{run_dir} holds {recorded.run.q.shape[1]} robots' run, not the {s.size} of {s.name!r}")
    return recorded.run


def lockstep_runner(out: Path) -> Runner:
    def run(s: Scenario, label: str) -> Run:
        where = out / "lockstep" / label
        where.mkdir(parents=True, exist_ok=True)
        scenario_file = where / "scenario.variant.json"
        scenario_file.write_text(s.model_dump_json(indent=2))
        cmd = [sys.executable, "-m", "swarm.cli", "launch", str(scenario_file), "--mode", "lockstep"]
        cmd += ["--out", str(where), "--force", "--quiet"]
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if done.returncode != 0 or not (where / "trajectory.csv").exists():
            why = (done.stderr.strip().splitlines() or ["no trajectory.csv"])[-1]
            raise SwarmError(f"lockstep launch of {label} failed (exit {done.returncode}): {why}; logs in {where}/")
        return run_from_results(where, s)

    return run


def simulator(mode: str) -> Runner:
    from swarm.sim import simulate

    return lambda s, label: simulate(s, "continuous" if mode == "continuous" else "discrete")


def _names(text: str | None) -> list[str] | None:
    return None if text is None else [x.strip() for x in text.split(",") if x.strip()]


def cmd_compare(args: argparse.Namespace) -> int:
    from swarm.io.compare import controllers_path, load_controllers, measure, parse_windows, plan, windows
    from swarm.io.compare_report import verdict_words, write_report
    from swarm.scenario import list_scenarios

    name = str(args.scenario)
    ctl_file = Path(args.controllers) if args.controllers else None
    is_path = Path(name).suffix in (".toml", ".json") or Path(name).exists()
    if not is_path and name not in list_scenarios() and controllers_path(name).exists():
        raise SwarmError(
            f"scenario {name!r} is not in this swarm's catalogue yet (see `swarm scenarios`); its controllers "
            f"file {controllers_path(name)} is ready: nothing compared"
        )
    settings = settings_from(args)
    base = settings.run_scenario(tick=True)
    ctl_file = ctl_file or controllers_path(base.name)
    if not ctl_file.exists():
        raise SwarmError(f"no controllers file for scenario {base.name!r} ({ctl_file}): give one with --controllers")
    ctl = load_controllers(ctl_file)
    boundaries = parse_windows(args.windows) if args.windows else ctl.windows_s
    variants = [] if args.variants == "none" else _names(args.variants)
    todo = plan(base, ctl, _names(args.laws), None if variants is None else [*variants, "nominal"])
    out = settings.out or default_out(base.name, "compare")
    prepare_out(out, force=True)  # compare writes compare.md/.json and PNGs, never a run's files
    if (out / "compare.md").exists() and not (settings.force or settings.out is None):
        raise SwarmError(f"--out {out} already holds a comparison: give another directory, or --force")
    for line in todo.skipped:
        print(f"swarm compare: skipped {line}")
    for line in todo.notes:
        print(f"swarm compare: {line}")
    runner = lockstep_runner(out) if args.compare_mode == "lockstep" else simulator(args.compare_mode)
    measured = []
    for entry, v, s in todo.jobs:
        start = time.monotonic()
        try:
            run = runner(s, f"{entry}-{v.name}")
        except (TypeError, NotImplementedError) as exc:  # a law the simulator cannot run yet (a draft)
            raise SwarmError(f"{entry} ({v.name}) did not run: {type(exc).__name__}: {exc}") from exc
        measured.append(measure(run, s, entry, v.name))
        n = measured[-1].numbers
        print(
            f"swarm compare: {entry:28s} {v.name:16s} RMS |e| {n['tracking_rms_m']:.3g} m, "
            f"RMS max |sigma| {n['coordination_rms_m']:.3g} m ({time.monotonic() - start:.1f} s)"
        )
    spans = windows(boundaries, base)
    figures = {"fmt": args.figure_format, "dpi": args.dpi}
    result: dict[str, Any] = write_report(out, base.name, args.compare_mode, measured, ctl, todo, spans, **figures)
    for c in result["findings"]:
        print(f"swarm compare: {c['statement']}: {verdict_words(c)}")
    print(f"swarm compare: {result['report']}, compare.json and {len(result['figures'])} figures in {out}/")
    return 0


def add_commands(sub: Any) -> None:
    sp = sub.add_parser(
        "compare",
        help="one scenario under several controllers: figures and a markdown table",
        description="Run one scenario under each controller of its controllers file (and the file's gain "
        "variants), then write compare.md, compare.json and the figures, and decide Section 6.5's findings.",
    )
    sp.add_argument("scenario", help="a shipped scenario name (see `swarm scenarios`) or a TOML path")
    sp.add_argument("--laws", help="comma-separated entries of the controllers file (default: all but the drafts)")
    sp.add_argument(
        "--mode",
        dest="compare_mode",
        choices=("discrete", "continuous", "lockstep"),
        default="discrete",
        help="simulator mode, or lockstep: every run a `swarm launch --mode lockstep` formation of processes "
        "(same numbers as discrete, minutes per run)",
    )
    sp.add_argument("--windows", help="path windows' boundaries [s], e.g. 0,27 (default: the controllers file's)")
    sp.add_argument("--variants", help="gain variants besides nominal, e.g. strong-tracking, or none (default: all)")
    sp.add_argument("--controllers", help="controllers file (default swarm/scenario/controllers/SCENARIO.toml)")
    add_flags(sp, "duration")
    add_flags(sp, "out", out="report directory (default runs/<scenario>-compare, replaced by the next comparison)")
    add_flags(sp, "force", force="write over a comparison already in --out")
    add_figure_flags(sp)
    sp.set_defaults(func=cmd_compare)
