"""Commands that need no running formation: scenarios, simulate, compare-modes, compare-run,
report, bench."""

from __future__ import annotations

import argparse
import importlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from swarm.cli.flags import add_flags, prepare_out, settings_from
from swarm.exceptions import SwarmError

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


def table(summary: dict[str, Any]) -> str:
    """A run's summary.json as an aligned two-column table."""
    m = summary["metrics"]
    settle = ", ".join(f"from {p['from_s']:g}: {p['settle_s']}" for p in m["tracking_settle"])
    coordination = ", ".join(f"from {p['from_s']:g}: {p['settle_s']}" for p in m["coordination_settle"])
    rows = [
        ("scenario", summary["scenario"]),
        ("law / mode", f"{summary['law']} / {summary['mode']}"),
        ("dt / limit", f"{summary['dt_s'] * 1e3:g} ms / {summary['sampled_stability_limit_s'] * 1e3:.3g} ms"),
        ("duration", f"{summary['duration_s']:g} s"),
        ("I peak / final", f"{m['I_peak']:.4g} / {m['I_final']:.3g}"),
        ("V initial / final", f"{m['V_initial']:.4g} / {m['V_final']:.3g}"),
        ("final ||e_i|| [m]", _norms(m["final_e_norm_m"])),
        ("final max ||sigma|| [m]", f"{m['final_sigma_max_m']:.3g}"),
        ("tracking settle [s]", settle),
        ("coordination settle [s]", coordination),
        ("max |v|, |omega|", f"{m['max_abs_v_m_s']:.4g} m/s, {m['max_abs_omega_rad_s']:.4g} rad/s"),
        ("edges min/max, changes", f"{m['edges_min']}/{m['edges_max']}, {m['edge_changes']}"),
    ]
    if "saturation" in summary:
        sat = summary["saturation"]
        holds = {k: v for k, v in sat.items() if k.endswith("_holds")}
        rows.append(("saturation bounds hold", ", ".join(f"{k[:-6]}: {v}" for k, v in holds.items())))
        if "tight_needed_omega_bar" in sat:  # the Chapter 4 saturated laws' (4.48)/(4.49) and the tight bound
            rows.append(
                (
                    "bounds needed (v, w)",
                    f"{sat.get('4.48_needed_v_bar', sat.get('4.63_needed_v_bar'))}, "
                    f"printed {sat.get('4.49_needed_omega_bar', sat.get('4.64_needed_omega_bar'))}, "
                    f"tight {sat['tight_needed_omega_bar']}",
                )
            )
        needed = {k: v for k, v in sat.items() if k.endswith(("_bound", "_needed")) and not isinstance(v, dict)}
        if needed and "tight_needed_omega_bar" not in sat:
            rows.append(("bounds", ", ".join(f"{k}: {v}" for k, v in needed.items())))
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
    from swarm.core.metrics import edge_counts
    from swarm.results import run_metrics, summarise, write_results
    from swarm.scenario.conditions import enforce
    from swarm.sim import simulate

    settings = settings_from(args)
    s = settings.run_scenario(tick=True)
    violations = enforce(s, settings.allow)
    out = settings.out or Path("runs/latest")
    prepare_out(out, force=settings.force or settings.out is None)  # runs/latest: the latest, by its name
    run = simulate(s, args.sim_mode)
    summary = summarise(run, s, args.sim_mode, violations)
    write_results(run, s, summary, out)
    if args.plot:
        from swarm.io.plots import plot_run

        series = run_metrics(run, s)
        starts = [0.0, *sorted({float(str(ev["t"])) for ev in run.events if ev["kind"] == "perturbation"})]
        plot_run(
            out,
            run.t,
            run.q,
            run.p_d,
            run.e,
            {"I": series["I"], "V": series["V"], "edges": edge_counts(run.adjacency)},
            starts,
        )
    print(table(summary))
    print(f"  results written to {out}/ (trajectory.csv, summary.json, events.jsonl{', *.png' if args.plot else ''})")
    return 0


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

    r = run_against_simulation(Path(args.run_dir), args.against)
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

    run_dir = Path(args.run_dir)
    for name in ("trajectory.csv", "summary.json", "scenario.json"):
        if not (run_dir / name).exists():
            raise SwarmError(f"{run_dir} is not a run directory: {name} is missing (see `swarm simulate --out`)")
    out = report(run_dir)
    print(f"swarm report: {out['report']} and {len(out['figures'])} figures in {run_dir}/")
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
    sp = sub.add_parser("scenarios", help="list the shipped scenarios")
    sp.set_defaults(func=cmd_scenarios)

    sp = sub.add_parser("simulate", help="run a scenario in the centralised simulator")
    sp.add_argument("scenario", help="a shipped scenario name (see `swarm scenarios`) or a TOML path")
    sp.add_argument("--mode", dest="sim_mode", choices=("discrete", "continuous"), default="discrete")
    add_flags(sp, "dt", dt="tick (discrete) or output grid (continuous) period [s] (default: the scenario's)")
    add_flags(sp, "duration", "graph", "law", "normaliser", "allow")
    add_flags(sp, "out", out="results directory (default runs/latest)")
    add_flags(sp, "force", force="write over a run already in --out")
    sp.add_argument("--plot", action="store_true", help="also write thesis-style PNG figures")
    sp.set_defaults(func=cmd_simulate)

    sp = sub.add_parser("compare-modes", help="RMS position difference of discrete runs against continuous mode")
    sp.add_argument("scenario")
    sp.add_argument("--dts", type=_period, nargs="+", default=[0.004, 0.002, 0.001], help="periods [s]")
    add_flags(sp, "duration")
    sp.add_argument("--json", help="also write the table as JSON here")
    sp.set_defaults(func=cmd_compare_modes)

    sp = sub.add_parser("compare-run", help="a recorded run against the simulator on the same scenario")
    sp.add_argument("run_dir")
    sp.add_argument("--mode", dest="against", choices=("discrete", "continuous"), default="continuous")
    sp.add_argument("--json", help="also write the figures as JSON here")
    sp.set_defaults(func=cmd_compare_run)

    sp = sub.add_parser("report", help="thesis-style figures and a markdown summary of a recorded run")
    sp.add_argument("run_dir")
    sp.set_defaults(func=cmd_report)

    sp = sub.add_parser("bench", help="run a benchmark; it prints its figures (and --json FILE writes them)")
    sp.add_argument("name", help="one of: " + ", ".join(BENCHMARKS))
    sp.add_argument("rest", nargs=argparse.REMAINDER, help="the benchmark's own options")
    sp.set_defaults(func=cmd_bench)
