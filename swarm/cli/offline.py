"""Commands that need no running formation: scenarios, simulate, compare-modes, compare-run,
report, bench."""

from __future__ import annotations

import argparse
import importlib
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from swarm.cli.flags import (
    RUN_FILES,
    add_figure_flags,
    add_flags,
    check_run_dir,
    default_out,
    prepare_out,
    settings_from,
)
from swarm.exceptions import SwarmError

if TYPE_CHECKING:
    from swarm.core.run import Run
    from swarm.scenario import Scenario

#: Where `swarm report RUN_DIR` writes when --out is not given: beside the run's own files (and
#: `simulate --plot`'s figures, which it would otherwise write over).
REPORT_DIR = "report"
BENCHMARKS = ("baseline", "dashboard", "host", "latency", "scale", "lockstep", "fidelity", "fastrt", "tick")


#: Above this many robots the table gives the spread of the final errors, not each robot's.
LIST_ROBOTS = 40


def _norms(values: list[float]) -> str:
    if len(values) <= LIST_ROBOTS:
        return ", ".join(f"{x:.3g}" for x in values)
    a = np.asarray(values, dtype=float)
    worst = int(np.argmax(a))
    return (
        f"median {np.median(a):.3g}, max {a[worst]:.3g} (robot {worst + 1}), {a.size} robots (summary.json lists each)"
    )


def _limit_ms(limit_s: float | None) -> str:
    """The sampled-data limit in ms; none (no bound, or a plug-in law with no estimate) as "none"."""
    return "none" if limit_s is None else f"{limit_s * 1e3:.3g} ms"


def table(summary: dict[str, Any]) -> str:
    """A run's summary.json as an aligned two-column table, in words and numbers (swarm.io.words)."""
    from swarm.io.words import bounds, key_words, number, settle, value_words

    m = summary["metrics"]
    tolerance = m.get("settle_tolerance_m")
    rows = [
        ("scenario", summary["scenario"]),
        ("law / mode", f"{summary['law']} / {summary['mode']}"),
        ("dt / limit", f"{summary['dt_s'] * 1e3:g} ms / {_limit_ms(summary['sampled_stability_limit_s'])}"),
        ("duration", f"{summary['duration_s']:g} s"),
        ("I peak / final", f"{number(m['I_peak'])} / {number(m['I_final'], digits=3)}"),
        ("V initial / final", f"{number(m['V_initial'])} / {number(m['V_final'], digits=3)}"),
        ("final ||e_i|| [m]", _norms(m["final_e_norm_m"])),
        ("final max ||sigma|| [m]", number(m["final_sigma_max_m"], digits=3)),
        ("tracking settle", settle(m["tracking_settle"], tolerance)),
        ("coordination settle", settle(m["coordination_settle"], tolerance)),
        ("max |v|, |omega|", f"{number(m['max_abs_v_m_s'], 'm/s')}, {number(m['max_abs_omega_rad_s'], 'rad/s')}"),
        ("edges min/max, changes", f"{m['edges_min']}/{m['edges_max']}, {m['edge_changes']}"),
    ]
    if "saturation" in summary:
        sat = summary["saturation"]
        rows.append(("saturation bounds", bounds(sat)))
        if "tight_needed_omega_bar" in sat:  # the Chapter 4 saturated laws' (4.48)/(4.49) and the tight bound
            v_needed = sat.get("4.48_needed_v_bar", sat.get("4.63_needed_v_bar"))
            w_printed = sat.get("4.49_needed_omega_bar", sat.get("4.64_needed_omega_bar"))
            rows.append(
                (
                    "bounds needed",
                    f"v {number(v_needed, 'm/s')}; omega {number(w_printed, 'rad/s')} as printed, "
                    f"{number(sat['tight_needed_omega_bar'], 'rad/s')} tight",
                )
            )
        needed = {k: v for k, v in sat.items() if k.endswith(("_bound", "_needed")) and not isinstance(v, dict)}
        if needed and "tight_needed_omega_bar" not in sat:
            rows.append(("bounds", "; ".join(f"{key_words(k)} {value_words(v)}" for k, v in needed.items())))
    for v in summary["violations"]:
        rows.append(("allowed violation", f"[{v['condition']}] {v['message']}"))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)


def cmd_scenarios(args: argparse.Namespace) -> int:
    from swarm.scenario import list_scenarios, load_scenario

    for name in list_scenarios():
        s = load_scenario(name)
        print(f"{name:28s} {s.size:3d} robots  {s.law.name:28s} {s.description}")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    from swarm.api import simulate
    from swarm.core.metrics import edge_counts
    from swarm.results import run_metrics

    settings = settings_from(args)
    s = settings.run_scenario(tick=True)
    default = settings.out is None
    out = settings.out or default_out(s.name, args.sim_mode)
    replacing = default and any((out / name).exists() for name in RUN_FILES)
    stream = dashboard_streamer(args)  # refused here, before the run, if it cannot be
    prepare_out(out, force=settings.force or default)  # the default: the latest run of this scenario and mode
    result = simulate(s, args.sim_mode, allow=settings.allow)  # checks the theorems' conditions first
    if replacing:
        print(f"swarm simulate: replacing the earlier run in {out}/ (--out keeps runs apart)")
    result.save(out, overwrite=True)
    run, summary = result.raw, result.summary
    figures: list[Path] = []
    if args.plot:
        from swarm.io.plots import plot_links, plot_run

        series = run_metrics(run, s)
        starts = [0.0, *sorted({float(str(ev["t"])) for ev in run.events if ev["kind"] == "perturbation"})]
        figures = plot_run(
            out,
            run.t,
            run.q,
            run.p_d,
            run.e,
            {"I": series["I"], "V": series["V"], "edges": edge_counts(run.adjacency)},
            starts,
            fmt=args.figure_format,
            dpi=args.dpi,
        )
        figures += plot_links(out, run.t, run.adjacency, fmt=args.figure_format, dpi=args.dpi)
    print(table(summary))
    drawn = f", {len(figures)} figures (*.{args.figure_format})" if figures else ""
    print(f"  results written to {out}/ (trajectory.csv, summary.json, events.jsonl{drawn})")
    if stream is not None:
        stream(run, s, args.sim_mode)
    return 0


def dashboard_streamer(args: argparse.Namespace) -> Callable[[Run, Scenario, str], None] | None:
    """What `simulate --dashboard` / `--save-rrd FILE` does with the run: the live dashboard's view of
    it in Rerun (swarm.io.replay.stream_simulation); None if neither was asked for."""
    if not (args.dashboard or args.save_rrd):
        return None
    from swarm.io.replay import stream_simulation

    save = Path(args.save_rrd) if args.save_rrd else None
    if save is not None:
        if save.suffix != ".rrd":
            raise SwarmError(f"--save-rrd {save}: give a file name ending in .rrd")
        save.parent.mkdir(parents=True, exist_ok=True)

    def stream(run: Run, s: Scenario, mode: str) -> None:
        stream_simulation(run, s, save=save, spawn=bool(args.dashboard), mode=mode)
        print(f"  dashboard: {'recorded to ' + str(save) if save else 'sent to the Rerun viewer'}")

    return stream


def cmd_compare_modes(args: argparse.Namespace) -> int:
    from swarm.sim.validation import mode_difference

    s = settings_from(args).run_scenario(tick=True)
    rows = mode_difference(s, args.dts)
    print(f"{s.name}: discrete vs continuous over {s.duration_s:g} s (positions, all robots)")
    print(f"  {'dt [ms]':>8}  {'RMS [m]':>10}  {'max [m]':>10}")
    for r in rows:
        print(f"  {r['dt_s'] * 1e3:8.3g}  {r['rms_m']:10.3e}  {r['max_m']:10.3e}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


def cmd_compare_run(args: argparse.Namespace) -> int:
    from swarm.sim.validation import run_against_simulation

    r = run_against_simulation(check_run_dir(Path(args.run_dir)), args.against)
    print(
        f"{r['scenario']}: recorded run vs {r['against']} simulation over {r['t_end_s']:g} s ({r['samples']} samples)"
    )
    print(f"  position difference RMS {r['rms_m']:.3e} m, max {r['max_m']:.3e} m")
    print(f"  final I: run {r['final_I_run']:.4g}, simulation {r['final_I_sim']:.4g}")
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=2) + "\n")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from swarm.io.report import report

    run_dir = check_run_dir(Path(args.run_dir))
    out = Path(args.out) if args.out else run_dir / REPORT_DIR
    done = report(run_dir, out, fmt=args.figure_format, dpi=args.dpi)
    print(f"swarm report: {done['report']} and {len(done['figures'])} figures (*.{args.figure_format}) in {out}/")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    if args.name not in BENCHMARKS:
        raise SwarmError(f"no benchmark {args.name!r}; benchmarks: {', '.join(BENCHMARKS)}")
    module = importlib.import_module(f"swarm.bench.{args.name}")
    return int(module.main(args.rest))


def _period(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} is not a period: give a positive, finite number of seconds")
    return value


def add_commands(sub: Any) -> None:
    sp = sub.add_parser("scenarios", help="list the shipped scenarios", description="List the shipped scenarios.")
    sp.set_defaults(func=cmd_scenarios)

    sp = sub.add_parser(
        "simulate",
        help="run a scenario in the centralised simulator",
        description="Run a scenario in the centralised simulator and write its results (trajectory.csv, "
        "summary.json, events.jsonl, scenario.json) to --out.",
    )
    sp.add_argument("scenario", help="a shipped scenario name (see `swarm scenarios`) or a TOML path")
    sp.add_argument(
        "--mode",
        dest="sim_mode",
        choices=("discrete", "continuous"),
        default="discrete",
        help="discrete: the laws held over each tick (ZOH), as the robots run them; continuous: the "
        "closed loop integrated (DOP853, rtol 1e-12), the reference (default discrete)",
    )
    add_flags(sp, "n")
    add_flags(sp, "dt", dt="tick (discrete) or output grid (continuous) period [s] (default: the scenario's)")
    add_flags(sp, "duration", "graph", "law", "normaliser", "allow")
    add_flags(sp, "out", out="results directory (default runs/<scenario>-<mode>, replaced by the next such run)")
    add_flags(sp, "force", force="write over a run already in --out")
    sp.add_argument("--plot", action="store_true", help="also write thesis-style figures into --out")
    add_figure_flags(sp, "--plot's figures")
    sp.add_argument(
        "--dashboard", action="store_true", help="then show the run in the Rerun viewer, as the live dashboard would"
    )
    sp.add_argument("--save-rrd", metavar="FILE.rrd", help="then write the run's dashboard recording to this file")
    sp.set_defaults(func=cmd_simulate)

    sp = sub.add_parser(
        "compare-modes",
        help="RMS position difference of discrete runs against continuous mode",
        description="The position difference of discrete runs at several ticks against the continuous run.",
    )
    sp.add_argument("scenario", help="a shipped scenario name (see `swarm scenarios`) or a TOML path")
    sp.add_argument(
        "--dts", type=_period, nargs="+", default=[0.004, 0.002, 0.001], help="periods [s] (default 0.004 0.002 0.001)"
    )
    add_flags(sp, "duration")
    sp.add_argument("--json", metavar="FILE", help="also write the table as JSON here")
    sp.set_defaults(func=cmd_compare_modes)

    sp = sub.add_parser(
        "compare-run",
        help="a recorded run against the simulator on the same scenario",
        description="Position difference of a recorded run against the simulator on its scenario.json.",
    )
    sp.add_argument("run_dir", metavar="RUN_DIR", help="a run's results directory (--out of simulate or launch)")
    sp.add_argument(
        "--mode",
        dest="against",
        choices=("discrete", "continuous"),
        default="continuous",
        help="the simulator mode to compare against (default continuous)",
    )
    sp.add_argument("--json", metavar="FILE", help="also write the figures as JSON here")
    sp.set_defaults(func=cmd_compare_run)

    sp = sub.add_parser(
        "report",
        help="thesis-style figures and a markdown summary of a recorded run",
        description=f"Thesis-style figures and report.md of a recorded run, written to RUN_DIR/{REPORT_DIR}/ "
        "(or --out): the run's own files and --plot's figures are left as they are.",
    )
    sp.add_argument("run_dir", metavar="RUN_DIR", help="a run's results directory (--out of simulate or launch)")
    sp.add_argument("--out", metavar="DIR", help=f"where to write the report (default RUN_DIR/{REPORT_DIR})")
    add_figure_flags(sp)
    sp.set_defaults(func=cmd_report)

    sp = sub.add_parser(
        "bench",
        help="run a benchmark; it prints its figures (and --json FILE writes them)",
        description="Run a benchmark (docs/benchmarks.md); `swarm bench NAME --help` lists its options.",
    )
    sp.add_argument("name", help="one of: " + ", ".join(BENCHMARKS))
    sp.add_argument("rest", nargs=argparse.REMAINDER, help="the benchmark's own options")
    sp.set_defaults(func=cmd_bench)
