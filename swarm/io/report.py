"""`swarm report RUN_DIR`: thesis-style figures and a markdown summary of any recorded run.

Reads only the results format (trajectory.csv, summary.json, events.jsonl, scenario.json), so a
run from the simulator and one from the distributed supervisor are reported the same way. The
report says everything in words and numbers with their units (swarm/io/words.py), never as
Python values: a missing number is a dash, a settle time never reached is "never".
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from swarm.core.metrics import phase_starts
from swarm.io.markdown import table
from swarm.io.plots import plot_links, plot_run
from swarm.io.recorded import load_recorded
from swarm.io.words import bounds, graph_words, number, perturbations, runtime_words, settle
from swarm.results import run_metrics
from swarm.scenario import Scenario


def report(run_dir: Path, out: Path | None = None, *, fmt: str = "png", dpi: int = 110) -> dict[str, Any]:
    """Write report.md and the figures (fmt: png, svg or pdf, at dpi) into `out` (default
    RUN_DIR/report, so that the run's own files and `simulate --plot`'s figures stay as they
    are); return what was written. I and V are the results format's own (swarm.results.run_metrics),
    on the links the run recorded (swarm.io.recorded)."""
    out = Path(out) if out is not None else run_dir / "report"
    rec = load_recorded(run_dir)
    run, scenario = rec.run, rec.scenario
    metrics = run_metrics(run, scenario)
    series = {"I": metrics["I"], "V": metrics["V"], "edges": metrics["edges"]}
    starts = phase_starts(run.events)
    figures = plot_run(out, run.t, run.q, run.p_d, run.e, series, starts, fmt=fmt, dpi=dpi)
    figures += plot_links(out, run.t, run.adjacency, fmt=fmt, dpi=dpi)
    (out / "report.md").write_text(markdown(rec.summary, scenario, run.q.shape[1], starts[1:], figures))
    return {"figures": [str(f) for f in figures], "report": str(out / "report.md"), "out": str(out)}


def markdown(
    summary: dict[str, Any], scenario: Scenario, robots: int, perturbed_at: list[float], figures: list[Path]
) -> str:
    """report.md: the run in words, its metrics in a table, the figures (beside it)."""
    m = summary.get("metrics", {})
    tolerance = m.get("settle_tolerance_m")
    final_e = [x for x in m.get("final_e_norm_m") or [] if isinstance(x, int | float)]
    metrics = [
        ("I peak / final [m²]", f"{number(m.get('I_peak'))} / {number(m.get('I_final'))}"),
        ("V initial / final", f"{number(m.get('V_initial'))} / {number(m.get('V_final'))}"),
        ("final max ‖e_i‖", number(max(final_e, default=None), "m")),
        ("final max ‖σ_ij‖", number(m.get("final_sigma_max_m"), "m")),
        ("tracking settle", settle(m.get("tracking_settle"), tolerance)),
        ("coordination settle", settle(m.get("coordination_settle"), tolerance)),
        ("max |v|, |ω|", f"{number(m.get('max_abs_v_m_s'), 'm/s')}, {number(m.get('max_abs_omega_rad_s'), 'rad/s')}"),
        (
            "edges min / max, changes",
            f"{number(m.get('edges_min'))} / {number(m.get('edges_max'))}, {number(m.get('edge_changes'))}",
        ),
    ]
    dt = summary.get("dt_s")
    lines = [
        f"# Run report: {summary.get('scenario', scenario.name)}",
        "",
        f"- law {summary.get('law', scenario.law.name)}, mode {summary.get('mode', '—')}, "
        f"dt {number(dt * 1e3 if isinstance(dt, int | float) else None, 'ms')}, "
        f"duration {number(summary.get('duration_s'), 's')}, {robots} robots",
        f"- graph: {graph_words(summary.get('graph'))}",
        f"- {perturbations(perturbed_at)}",
        "",
        table([{"metric": k, "value": v} for k, v in metrics], ["metric", "value"]),
    ]
    for v in summary.get("violations", []):
        lines += ["", f"Allowed violation [{v.get('condition')}]: {v.get('message')}"]
    if "saturation" in summary:
        lines += ["", f"Saturation bounds: {bounds(summary['saturation'])}."]
    if "runtime" in summary:
        lines += ["", runtime_words(summary["runtime"])]
    lines += ["", "## Figures", ""] + [f"![{f.stem}]({f.name})" for f in figures]
    return "\n".join(lines) + "\n"
