"""`swarm report RUN_DIR`: thesis-style figures and a markdown summary of any recorded run.

Reads only the results format (trajectory.csv, summary.json, events.jsonl, scenario.json), so a
run from the simulator and one from the distributed supervisor are reported the same way.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from swarm.core.gains import formation_gains_on
from swarm.core.geometry import FloatArray
from swarm.core.graph import BoolArray
from swarm.core.metrics import formation_index, lyapunov, phase_starts
from swarm.core.run import forward_fill
from swarm.io.markdown import table
from swarm.io.plots import plot_run
from swarm.results import read_trajectory_csv
from swarm.scenario import Scenario


def _grid(cols: dict[str, np.ndarray]) -> tuple[FloatArray, dict[str, FloatArray]]:
    """Columns as (T, N) arrays on the run's time grid; missing samples filled (swarm.core.run.forward_fill)."""
    times = np.unique(cols["t"])
    n = int(cols["agent"].max())
    k = np.searchsorted(times, cols["t"])
    i = cols["agent"] - 1
    out: dict[str, FloatArray] = {}
    for name in ("x", "y", "theta", "x_d", "y_d", "e_x", "e_y", "theta_e", "v", "omega"):
        a = np.full((times.size, n), np.nan)
        a[k, i] = cols[name]
        out[name] = forward_fill(a)
    return times, out


def _adjacency(times: FloatArray, n: int, scenario: Scenario, events: list[dict[str, Any]]) -> BoolArray:
    gains = scenario.formation_gains()
    if gains.adjacency is not None and not any(str(e["kind"]).startswith("edge-") for e in events):
        return np.broadcast_to(gains.adjacency, (times.size, n, n)).copy()
    adj = np.zeros((times.size, n, n), dtype=bool)
    current = np.zeros((n, n), dtype=bool)
    changes = sorted(((float(e["t"]), e) for e in events if str(e["kind"]).startswith("edge-")), key=lambda c: c[0])
    c = 0
    for r, t in enumerate(times):
        while c < len(changes) and changes[c][0] <= t + 1e-9:
            a, b = (int(v) - 1 for v in changes[c][1]["agents"])
            current[a, b] = current[b, a] = changes[c][1]["kind"] == "edge-added"
            c += 1
        adj[r] = current
    return adj


def report(run_dir: Path) -> dict[str, Any]:
    """Write the figures and report.md into run_dir; return what was written and the key figures."""
    scenario = Scenario.model_validate_json((run_dir / "scenario.json").read_text())
    summary = json.loads((run_dir / "summary.json").read_text())
    events_file = run_dir / "events.jsonl"
    events = [json.loads(x) for x in events_file.read_text().splitlines() if x] if events_file.exists() else []
    times, a = _grid(read_trajectory_csv(run_dir / "trajectory.csv"))
    n = a["x"].shape[1]
    q = np.stack((a["x"], a["y"], a["theta"]), axis=-1)
    p_d = np.stack((a["x_d"], a["y_d"]), axis=-1)
    e = np.stack((a["e_x"], a["e_y"]), axis=-1)
    l = scenario.reference.shape.evaluate(times).l
    adj = _adjacency(times, n, scenario, events)
    gains = scenario.formation_gains()
    pairs = np.stack([formation_gains_on(gains, m).c_sigma for m in adj])
    series = {
        "I": formation_index(q[..., :2], l),
        "V": lyapunov(scenario.law, e, a["theta_e"], gains.c_e, pairs),
        "edges": adj.sum(axis=(1, 2)) / 2,
    }
    starts = phase_starts(events)
    figures = plot_run(run_dir, times, q, p_d, e, series, starts)
    m = summary.get("metrics", {})
    metrics = [
        ("I peak / final", f"{m.get('I_peak')} / {m.get('I_final')}"),
        ("V initial / final", f"{m.get('V_initial')} / {m.get('V_final')}"),
        ("final max |e_i| [m]", max((x for x in m.get("final_e_norm_m") or [] if x is not None), default=None)),
        ("final max |sigma_ij| [m]", m.get("final_sigma_max_m")),
        ("tracking settle [s]", m.get("tracking_settle")),
        ("coordination settle [s]", m.get("coordination_settle")),
        ("max |v| [m/s], |omega| [rad/s]", f"{m.get('max_abs_v_m_s')}, {m.get('max_abs_omega_rad_s')}"),
        ("edges min / max, changes", f"{m.get('edges_min')} / {m.get('edges_max')}, {m.get('edge_changes')}"),
    ]
    lines = [
        f"# Run report: {summary.get('scenario', scenario.name)}",
        "",
        f"- law: `{summary.get('law')}`, mode: `{summary.get('mode')}`, dt: {summary.get('dt_s')} s, "
        f"duration: {summary.get('duration_s')} s, robots: {n}",
        f"- graph: `{json.dumps(summary.get('graph'))}`",
        f"- perturbations at t = {', '.join(f'{s:g}' for s in starts[1:]) or 'none'} s",
        "",
        table([{"metric": k, "value": str(v)} for k, v in metrics], ["metric", "value"]),
    ]
    if "saturation" in summary:
        lines += [
            "",
            "Saturation bounds: "
            + ", ".join(f"{k} = {v}" for k, v in summary["saturation"].items() if k.endswith("_holds")),
        ]
    if "runtime" in summary:
        rt = summary["runtime"]
        lines += [
            "",
            f"Runtime: stopped {rt.get('stopped')}, {rt.get('ticks_recorded')} ticks recorded, "
            f"{rt.get('samples_missing')} samples missing, asymmetric edge samples "
            f"{rt.get('asymmetric_edge_samples')}.",
        ]
    lines += ["", "## Figures", ""] + [f"![{f.stem}]({f.name})" for f in figures]
    (run_dir / "report.md").write_text("\n".join(lines) + "\n")
    return {"figures": [str(f) for f in figures], "report": str(run_dir / "report.md")}
