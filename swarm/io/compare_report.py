"""`swarm compare`'s report: Section 6.5's findings decided from the measured numbers, the
markdown table (compare.md), the numbers (compare.json) and the figures (swarm.io.compare_plots).

Section 6.5: "by choosing stronger tracking gains in comparison to the mutual coupling gains, the
robots in the formation focus on tracking of individual trajectories. Conversely, when the mutual
coupling gains dominate the tracking gains, the robots' priority is to keep the desired formation
shape with less attention paid to tracking robots' individual desired trajectories." Four
measurable findings, each judged per law against its own nominal run (those about following
one's own path only on laws that track: not on pure coordination):

- strong-tracking lowers the tracking error (RMS ||e_i||);
- strong-tracking lowers the excursion (the robots the perturbation did not move stay on their paths);
- strong-coupling lowers the coordination error (RMS max ||sigma_ij||): the shape is kept;
- strong-coupling raises the excursion (they leave their paths to keep the shape).

A finding holds for a law when the number moves the stated way by more than REL_TOL of the
nominal value; it is "supported" when it holds for every law it could be judged on, else "not
supported" (with how many it held for); "not judged" without the variant or a perturbation.
`verdict_words` says it in a sentence: for which laws it did not hold, with the numbers, and
which laws were not judged and why.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swarm.io.compare import NOMINAL, Controllers, GainVariant, Measured, Plan
from swarm.io.compare_plots import plot_comparison
from swarm.io.markdown import table

REL_TOL = 0.01


@dataclass(frozen=True)
class Finding:
    key: str
    statement: str
    kind: str  # "tracking" (the variant with tracking > coupling) or "coupling"
    metric: str
    lower: bool  # the finding says the metric goes down
    tracking_laws: bool  # judged only on laws that track their paths (not pure coordination)


FINDINGS = (
    Finding(
        "tracking-error",
        "stronger tracking gains → robots track their own paths",
        "tracking",
        "tracking_rms_m",
        True,
        True,
    ),
    Finding(
        "tracking-excursion",
        "stronger tracking gains → unperturbed robots stay on their paths",
        "tracking",
        "excursion_m",
        True,
        True,
    ),
    Finding(
        "coupling-shape",
        "stronger coupling gains → the formation shape is kept",
        "coupling",
        "coordination_rms_m",
        True,
        False,
    ),
    Finding(
        "coupling-excursion",
        "stronger coupling gains → unperturbed robots leave their paths to keep it",
        "coupling",
        "excursion_m",
        False,
        True,
    ),
)
METRIC_LABEL = {
    "tracking_rms_m": "RMS ‖e‖ [m]",
    "excursion_m": "excursion [m]",
    "coordination_rms_m": "RMS max ‖σ‖ [m]",
}


def variant_of(kind: str, variants: list[GainVariant]) -> GainVariant | None:
    for v in variants:
        if (v.tracking > v.coupling) if kind == "tracking" else (v.coupling > v.tracking):
            return v
    return None


#: Why a law was not judged on a finding, by cause (verdict_words groups the laws by it).
NOT_TRACKING = "no tracking gains: pure coordination"
NO_PERTURBATION = "no perturbation to measure an excursion after"


def judge(numbers: dict[tuple[str, str], dict[str, Any]], variants: list[GainVariant]) -> list[dict[str, Any]]:
    """The findings from numbers {(entry, variant): numbers}: a pure function of the numbers.
    Each says which laws it held for (evidence) and which it could not be judged on, and why."""
    out = []
    for f in FINDINGS:
        v = variant_of(f.kind, variants)
        evidence = []
        unjudged: list[dict[str, str]] = []
        for (entry, name), nom in numbers.items():
            if name != NOMINAL or v is None:
                continue
            if f.tracking_laws and not nom.get("tracks", True):
                unjudged.append({"entry": entry, "why": NOT_TRACKING})
                continue
            if (entry, v.name) not in numbers:
                unjudged.append({"entry": entry, "why": f"no {v.name} run"})
                continue
            a, b = nom.get(f.metric), numbers[(entry, v.name)].get(f.metric)
            if a is None or b is None:
                why = NO_PERTURBATION if f.metric == "excursion_m" else f"no {METRIC_LABEL[f.metric]} measured"
                unjudged.append({"entry": entry, "why": why})
                continue
            holds = b < a * (1 - REL_TOL) if f.lower else b > a * (1 + REL_TOL) + 1e-12
            change = (b - a) / a if a else None
            evidence.append({"entry": entry, "nominal": a, "variant": b, "change": change, "holds": bool(holds)})
        held = sum(e["holds"] for e in evidence)
        verdict = "not judged" if not evidence else "supported" if held == len(evidence) else "not supported"
        out.append(
            {
                "finding": f.key,
                "statement": f.statement,
                "variant": v.name if v else None,
                "metric": f.metric,
                "verdict": verdict,
                "held": held,
                "judged": len(evidence),
                "evidence": evidence,
                "lower": f.lower,
                "not_judged": unjudged,
                "kind": f.kind,
            }
        )
    return out


def _laws(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _failed(c: dict[str, Any], e: dict[str, Any]) -> str:
    """One law the finding does not hold for: its numbers and which way they went."""
    a, b = e["nominal"], e["variant"]
    unit = " m" if c["metric"].endswith("_m") else ""
    pct = "" if e["change"] is None else f", {e['change'] * 100:+.1f} %"
    wanted = "fall" if c["lower"] else "rise"
    if (b < a) == c["lower"] and b != a:
        went = f"{'fell' if c['lower'] else 'rose'} by less than {REL_TOL:.0%}"
    else:
        went = "did not change" if b == a else f"{'rose' if c['lower'] else 'fell'} instead"
    return f"{e['entry']} ({_num(a)}{unit} → {_num(b)}{unit}{pct}: {went}; the finding needs it to {wanted})"


def verdict_words(c: dict[str, Any]) -> str:
    """A finding's verdict in a sentence: for how many laws it held, for which it did not and by what
    numbers, and which laws it could not be judged on and why."""
    metric = METRIC_LABEL.get(c["metric"], c["metric"])
    if c["variant"] is None:
        wanted = "tracking stronger than coupling" if c.get("kind") == "tracking" else "coupling stronger than tracking"
        return f"not judged: the controllers file has no gain variant with {wanted}"
    parts = []
    if c["judged"]:
        n, held = c["judged"], c["held"]
        every = "the one law judged" if n == 1 else f"each of the {n} laws judged"
        parts.append(f"holds for {every if held == n else f'{held} of {n} laws'} ({metric}, nominal → {c['variant']})")
        failed = [_failed(c, e) for e in c["evidence"] if not e["holds"]]
        if failed:
            parts.append("not for " + "; ".join(failed))
    reasons: dict[str, list[str]] = {}
    for x in c.get("not_judged", []):
        reasons.setdefault(x["why"], []).append(x["entry"])
    if reasons:
        parts.append("not judged on " + ", ".join(f"{_laws(names)} ({why})" for why, names in reasons.items()))
    text = "; ".join(parts) or "no law to judge it on"
    return text if text.startswith(c["verdict"]) else f"{c['verdict']}: {text}"


def _shown(path: str) -> str:
    """A shipped file as swarm/...; any other as given."""
    p = Path(path).resolve()
    root = Path(__file__).resolve().parent.parent.parent
    return str(p.relative_to(root)) if p.is_relative_to(root / "swarm") else path


def _settle(phases: list[dict[str, Any]]) -> str:
    return " / ".join("never" if p["settle_s"] is None else f"{p['settle_s']:.3g}" for p in phases)


def _num(x: float | None) -> str:
    return "—" if x is None else f"{x:.3g}"


def _evidence(c: dict[str, Any]) -> str:
    parts = []
    for e in c["evidence"]:
        pct = "" if e["change"] is None else f" ({e['change'] * 100:+.0f} %)"
        parts.append(f"{e['entry']} {_num(e['nominal'])} → {_num(e['variant'])}{pct}{'' if e['holds'] else ' ✗'}")
    return "; ".join(parts) or "—"


def markdown(
    scenario_name: str,
    mode: str,
    measured: list[Measured],
    claims: list[dict[str, Any]],
    ctl: Controllers,
    plan: Plan,
    spans: list[tuple[float, float]],
    figures: list[Path],
) -> str:
    s0 = measured[0].scenario
    rows = []
    for m in measured:
        n = m.numbers
        rows.append(
            {
                **n,
                "law": m.entry,
                "variant": m.variant,
                "dt": f"{n['dt_s'] * 1e3:.3g}",
                "track": _num(n["tracking_rms_m"]),
                "coord": _num(n["coordination_rms_m"]),
                "I_mean": _num(n["I_mean"]),
                "I_peak": _num(n["I_peak_after_perturbation"]),
                "exc": _num(n["excursion_m"]),
                "ts": _settle(n["tracking_settle"]),
                "cs": _settle(n["coordination_settle"]),
                "effort": _num(n["effort"]),
            }
        )
    cols = ["law", "variant", "dt", "track", "coord", "I_mean", "I_peak", "exc", "ts", "cs", "effort"]
    head = [
        "law",
        "variant",
        "dt [ms]",
        "RMS ‖e‖ [m]",
        "RMS max‖σ‖ [m]",
        "mean I [m²]",
        "peak I after t_p [m²]",
        "excursion [m]",
        "tracking settle [s]",
        "coordination settle [s]",
        "effort ∫Σ(v²+ω²)dt",
    ]
    starts = [p["from_s"] for p in measured[0].numbers["tracking_settle"]]
    variants = ", ".join(f"{v.name} (C^e ×{v.tracking:g}, C^σ and c^θ_ij ×{v.coupling:g})" for v in ctl.variants)
    lines = [
        f"# Controllers compared: {scenario_name}",
        "",
        f"- mode `{mode}`, {s0.duration_s:g} s, {s0.size} robots, controllers from `{_shown(ctl.source)}`",
        f"- gain variants: {variants or 'none'}",
        "- path windows: " + ", ".join(f"{a:g}–{b:g} s" for a, b in spans),
        f"- settle times: phases from t = {', '.join(f'{x:g}' for x in starts)} s (`a / b`), "
        f"tolerance {s0.settle_tolerance_m:g} m",
    ]
    lines += [f"- skipped: {x}" for x in plan.skipped]
    lines += [f"- {x}" for x in plan.notes]
    for c, runs in plan.allowed.items():
        lines.append(f"- condition [{c}] broken, allowed by the scenario, in: " + (
            "every run" if len(runs) == len(plan.jobs) else ", ".join(runs)))  # fmt: skip
    lines += [
        "",
        table(rows, cols, head),
        "",
        "RMS over time (and robots) of ‖e_i‖ and of max_ij ‖σ_ij‖ (all pairs); I (3.54); excursion: after the "
        "first perturbation, the largest rise of an undisplaced robot's ‖e_j‖ over its value just before; "
        "effort of the applied inputs in m²/s + rad²/s (ω: the turn rate, a car-like's v tan φ / l).",
        "",
        "## Section 6.5's findings, from these numbers",
        "",
        table(
            [
                {
                    "f": c["statement"],
                    "by": f"{METRIC_LABEL[c['metric']]}, nominal → {c['variant']}",
                    "v": f"**{c['verdict']}**" + (f" ({c['held']} of {c['judged']} laws)" if c["judged"] else ""),
                    "e": _evidence(c),
                }
                for c in claims
            ],
            ["f", "by", "v", "e"],
            ["finding", "measured by", "verdict", "per law (✗: does not hold)"],
        ),
        "",
        f"A finding holds for a law when the number moves the stated way by more than {REL_TOL:.0%}.",
        "",
        *[f"- {c['statement']}: {verdict_words(c)}" for c in claims],
        "",
        "## Figures",
        "",
        *[f"![{f.stem}]({f.name})" for f in figures],
    ]
    return "\n".join(lines) + "\n"


def write_report(
    out: Path,
    scenario_name: str,
    mode: str,
    measured: list[Measured],
    ctl: Controllers,
    plan: Plan,
    spans: list[tuple[float, float]],
    *,
    fmt: str = "png",
    dpi: int = 110,
) -> dict[str, Any]:
    """compare.md, compare.json and the figures (fmt: png, svg, pdf, at dpi) into out; returns the
    findings and file names."""
    out.mkdir(parents=True, exist_ok=True)
    claims = judge({(m.entry, m.variant): m.numbers for m in measured}, ctl.variants)
    figures = plot_comparison(out, measured, spans, fmt=fmt, dpi=dpi)
    (out / "compare.md").write_text(markdown(scenario_name, mode, measured, claims, ctl, plan, spans, figures))
    data = {
        "scenario": scenario_name,
        "mode": mode,
        "controllers": ctl.source,
        "windows_s": [list(w) for w in spans],
        "variants": [v.__dict__ for v in ctl.variants],
        "skipped": plan.skipped,
        "notes": plan.notes,
        "allowed": plan.allowed,
        "runs": [{"law": m.entry, "variant": m.variant, **m.numbers} for m in measured],
        "findings": claims,
    }
    (out / "compare.json").write_text(json.dumps(data, indent=2) + "\n")
    return {"findings": claims, "figures": [f.name for f in figures], "report": str(out / "compare.md")}


__all__ = ["FINDINGS", "REL_TOL", "judge", "markdown", "verdict_words", "write_report"]
