"""The `swarm` command line: wiring only; the work is in the library and agents/."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from swarm.exceptions import SwarmError


def _scenario_with_options(args: argparse.Namespace) -> Any:
    from swarm.scenario import LawConfig, load_scenario, parse_graph_option

    s = load_scenario(args.scenario)
    changes: dict[str, Any] = {}
    if getattr(args, "dt", None) is not None:
        changes["dt_s"] = args.dt
    if getattr(args, "duration", None) is not None:
        changes["duration_s"] = args.duration
    if getattr(args, "graph", None) is not None:
        changes["graph"] = parse_graph_option(args.graph)
    if getattr(args, "law", None) is not None:
        law = s.law.model_dump()
        law["name"] = args.law
        if not args.law.startswith("saturated"):
            law["alpha"] = law["beta"] = None
        changes["law"] = LawConfig.model_validate(law)
    if getattr(args, "normaliser", None) is not None:
        changes["law"] = LawConfig.model_validate({**(changes.get("law") or s.law).model_dump(),
                                                   "normaliser": args.normaliser})
    return s.replace(**changes) if changes else s


def cmd_scenarios(args: argparse.Namespace) -> int:
    from swarm.scenario import list_scenarios, load_scenario

    for name in list_scenarios():
        s = load_scenario(name)
        print(f"{name:28s} {s.size:3d} robots  {s.law.name:28s} {s.description}")
    return 0


def _table(summary: dict[str, Any]) -> str:
    m = summary["metrics"]
    rows = [
        ("scenario", summary["scenario"]),
        ("law / mode", f"{summary['law']} / {summary['mode']}"),
        ("dt / limit", f"{summary['dt_s'] * 1e3:g} ms / {summary['sampled_stability_limit_s'] * 1e3:.3g} ms"),
        ("duration", f"{summary['duration_s']:g} s"),
        ("I peak / final", f"{m['I_peak']:.4g} / {m['I_final']:.3g}"),
        ("V initial / final", f"{m['V_initial']:.4g} / {m['V_final']:.3g}"),
        ("final ||e_i|| [m]", ", ".join(f"{x:.3g}" for x in m["final_e_norm_m"])),
        ("final max ||sigma|| [m]", f"{m['final_sigma_max_m']:.3g}"),
        ("tracking settle [s]", ", ".join(f"from {p['from_s']:g}: {p['settle_s']}" for p in m["tracking_settle"])),
        ("coordination settle [s]",
         ", ".join(f"from {p['from_s']:g}: {p['settle_s']}" for p in m["coordination_settle"])),
        ("max |v|, |omega|", f"{m['max_abs_v_m_s']:.4g} m/s, {m['max_abs_omega_rad_s']:.4g} rad/s"),
        ("edges min/max, changes", f"{m['edges_min']}/{m['edges_max']}, {m['edge_changes']}"),
    ]
    if "saturation" in summary:
        sat = summary["saturation"]
        holds = {k: v for k, v in sat.items() if k.endswith("_holds")}
        rows.append(("saturation bounds hold", ", ".join(f"{k[:-6]}: {v}" for k, v in holds.items())))
        rows.append(("bounds needed (v, w)", f"{sat.get('4.48_needed_v_bar', sat.get('4.63_needed_v_bar'))}, "
                     f"printed {sat.get('4.49_needed_omega_bar', sat.get('4.64_needed_omega_bar'))}, "
                     f"tight {sat['tight_needed_omega_bar']}"))
    for v in summary["violations"]:
        rows.append(("allowed violation", f"[{v['condition']}] {v['message']}"))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)


def cmd_simulate(args: argparse.Namespace) -> int:
    from swarm.conditions import enforce
    from swarm.metrics import edge_counts
    from swarm.results import run_metrics, summarise, write_results
    from swarm.sim import simulate

    s = _scenario_with_options(args)
    violations = enforce(s, tuple(args.allow or ()))
    run = simulate(s, args.mode)
    summary = summarise(run, s, args.mode, violations)
    out = Path(args.out)
    write_results(run, s, summary, out)
    if args.plot:
        from swarm.plots import plot_run

        series = run_metrics(run, s)
        starts = [0.0, *sorted({float(ev["t"]) for ev in run.events if ev["kind"] == "perturbation"})]
        plot_run(out, run.t, run.q, run.p_d, run.e, {"I": series["I"], "V": series["V"],
                                                     "edges": edge_counts(run.adjacency)}, starts)
    print(_table(summary))
    print(f"  results written to {out}/ (trajectory.csv, summary.json, events.jsonl{', *.png' if args.plot else ''})")
    return 0


def cmd_compare_modes(args: argparse.Namespace) -> int:
    from swarm.validation import mode_difference

    s = _scenario_with_options(args)
    rows = mode_difference(s, args.dts)
    print(f"{s.name}: discrete vs continuous over {s.duration_s:g} s (positions, all robots)")
    print(f"  {'dt [ms]':>8}  {'RMS [m]':>10}  {'max [m]':>10}")
    for r in rows:
        print(f"  {r['dt_s'] * 1e3:8.3g}  {r['rms_m']:10.3e}  {r['max_m']:10.3e}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="swarm", description="Formation control of unicycle robots (thesis Ch. 4).")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sp = sub.add_parser("scenarios", help="list the shipped scenarios")
    sp.set_defaults(func=cmd_scenarios)

    sp = sub.add_parser("simulate", help="run a scenario in the centralised simulator")
    sp.add_argument("scenario", help="a shipped scenario name (see `swarm scenarios`) or a TOML path")
    sp.add_argument("--mode", choices=("discrete", "continuous"), default="discrete")
    sp.add_argument("--dt", type=float, help="tick (discrete) or output grid (continuous) period [s]")
    sp.add_argument("--duration", type=float, help="run length [s]")
    sp.add_argument("--graph", help="none | chain | ring | all-to-all | range:RADIUS[:HYSTERESIS]")
    sp.add_argument("--law", choices=("tracking-coordination", "angular-synchronisation", "pure-coordination",
                                      "leader-follower", "saturated", "saturated-pure-coordination"))
    sp.add_argument("--normaliser", choices=("thesis", "per-edge"), help="saturated laws' coupling normaliser")
    sp.add_argument("--allow", nargs="*", metavar="CONDITION",
                    help="run although these conditions fail (ids as printed; 'all' for every one)")
    sp.add_argument("--out", default="runs/latest", help="results directory (default: runs/latest)")
    sp.add_argument("--plot", action="store_true", help="also write thesis-style PNG figures")
    sp.set_defaults(func=cmd_simulate)

    sp = sub.add_parser("compare-modes", help="RMS position difference of discrete runs against continuous mode")
    sp.add_argument("scenario")
    sp.add_argument("--dts", type=float, nargs="+", default=[0.004, 0.002, 0.001], help="periods [s]")
    sp.add_argument("--duration", type=float)
    sp.add_argument("--json", help="also write the table as JSON here")
    sp.set_defaults(func=cmd_compare_modes)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except SwarmError as exc:
        print(f"swarm: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
