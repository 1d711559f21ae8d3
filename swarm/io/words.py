"""A run's numbers in words, for people (`swarm report`'s report.md, the tables `swarm simulate`
and `swarm launch` print): numbers with their units, lists as "a, b and c", a settle time never
reached as "never", a missing number as a dash; never a Python value (None, True, a dict).
"""

from __future__ import annotations

from typing import Any


def number(x: Any, unit: str = "", digits: int = 4) -> str:
    """A number for people: `digits` significant digits and its unit; none (or not a number) is a dash."""
    if isinstance(x, bool) or not isinstance(x, int | float) or x != x:
        return "—"
    return f"{x:.{digits}g}{' ' + unit if unit else ''}"


def times(values: list[float]) -> str:
    """Times in seconds as a list in words: "15 s" , "15 s and 30 s", "5 s, 15 s and 30 s"."""
    shown = [f"{v:g} s" for v in values]
    return shown[0] if len(shown) == 1 else ", ".join(shown[:-1]) + " and " + shown[-1]


def perturbations(starts: list[float]) -> str:
    """The perturbations of a run (the phase starts after 0), in words."""
    return f"perturbations at t = {times(starts)}" if starts else "no perturbations"


def settle(phases: list[dict[str, Any]] | None, tolerance_m: Any) -> str:
    """Settle times per phase: "from 0 s: 12.3 s; from 15 s: never (within 0.005 m)"."""
    if not phases:
        return "—"
    within = f" (within {number(tolerance_m, 'm')})" if isinstance(tolerance_m, int | float) else ""
    parts = [
        f"from {p['from_s']:g} s: " + ("never" if p.get("settle_s") is None else number(p["settle_s"], "s"))
        for p in phases
    ]
    return "; ".join(parts) + within


def graph_words(graph: dict[str, Any] | None) -> str:
    """A summary's graph in words: "all-to-all", "range 0.9 m (hysteresis 0.1 m)", "3 edges: 1-2, 2-3, 1-3"."""
    if not graph:
        return "—"
    kind = str(graph.get("kind", "?"))
    if kind == "range":
        text = f"range {number(graph.get('radius_m'), 'm')}"
        extra = [f"{k.removesuffix('_m')} {number(v, 'm')}" for k, v in graph.items() if k.endswith("_m") and v]
        extra = [x for x in extra if not x.startswith("radius")]
        return text + (f" ({', '.join(extra)})" if extra else "")
    if kind == "edges":
        pairs = ["-".join(str(i) for i in e.get("between", ())) for e in graph.get("edges", [])]
        return f"{len(pairs)} edge{'s' * (len(pairs) != 1)}: {', '.join(pairs) or 'none'}"
    return kind


def bounds(saturation: dict[str, Any]) -> str:
    """Which saturation bounds held: "(4.48) holds, (4.49) does not hold, tight holds"."""
    said = []
    for key, held in saturation.items():
        if key.endswith("_holds"):
            name = key.removesuffix("_holds")
            name = f"({name})" if name[:1].isdigit() else name
            said.append(f"{name} {'holds' if held else 'does not hold'}")
    return ", ".join(said) or "—"


def runtime_words(rt: dict[str, Any]) -> str:
    """A distributed run's runtime section in a sentence (what it holds of it)."""
    parts = [f"stopped {rt.get('stopped', '—')}" + (f" ({rt['reason']})" if rt.get("reason") else "")]
    for key, label in (
        ("ticks_recorded", "ticks recorded"),
        ("samples_missing", "samples missing"),
        ("asymmetric_edge_samples", "asymmetric edge samples"),
    ):
        if isinstance(rt.get(key), int | float):
            parts.append(f"{rt[key]:g} {label}")
    return "Runtime: " + ", ".join(parts) + "."


def value_words(v: Any) -> str:
    """Any summary value in words: numbers to 4 significant digits, yes/no, lists joined, none a dash."""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, list | tuple):
        return ", ".join(value_words(x) for x in v) or "—"
    if isinstance(v, dict):
        return "; ".join(f"{k} {value_words(x)}" for k, x in v.items()) or "—"
    return number(v) if v is None or isinstance(v, int | float) else str(v)


def key_words(key: str) -> str:
    """A summary key in words: "3.52_v_bound" -> "(3.52) v bound", "tight_holds" -> "tight holds"."""
    head, _, rest = key.partition("_")
    if head[:1].isdigit() and rest:
        return f"({head}) {rest.replace('_', ' ')}"
    return key.replace("_", " ")
