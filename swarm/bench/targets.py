"""The performance targets, each with its benchmark command, figure, ratio to raw Zenoh and limit.

Rendered into docs/benchmarks.md by swarm.bench.doc from the JSON the commands wrote; the figures
are read from those files, never typed here. `LIMITS` says, per target, what the profiles showed
limits it on this machine (2 cores); it is prose, kept next to the figures it explains.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

Loader = Callable[[str], dict[str, Any] | None]


@dataclass(frozen=True)
class Outcome:
    figure: str
    raw: str
    ratio: str
    met: bool | None  # None: not measured


@dataclass(frozen=True)
class Target:
    name: str
    goal: str
    bench: str  # key of swarm.bench.doc_text.COMMANDS
    measure: Callable[[Loader], Outcome]


def _none(why: str = "not measured") -> Outcome:
    return Outcome(why, "", "", None)


def _point(d: dict[str, Any] | None, **match: Any) -> dict[str, Any] | None:
    for p in (d or {}).get("points", []):
        if all(p.get(k) == v for k, v in match.items()):
            return p
    return None


def _fmt(x: Any, unit: str = "") -> str:
    if x is None:
        return "—"
    return f"{x:.4g} {unit}".strip() if isinstance(x, float) else f"{x} {unit}".strip()


def _scale(n: int, rate: float, key: str) -> Callable[[Loader], Outcome]:
    def measure(load: Loader) -> Outcome:
        p = _point(load(key), agents=n, rate_hz=rate)
        if p is None:
            return _none()
        held = p.get("ok", False) and (p.get("deadline_miss_pct") or 100.0) < 1.0
        held = held and (p.get("achieved_rate_hz") or 0.0) >= 0.99 * rate
        fig = f"{_fmt(p.get('achieved_rate_hz'), 'Hz')} achieved, {_fmt(p.get('deadline_miss_pct'))} % misses"
        fig += f" ({p['processes']} hosts)" if p.get("processes", n) < n else ""
        raw = f"{_fmt(p.get('baseline_steps_per_s'))} steps/s ({_fmt(p.get('baseline_miss_pct'))} % misses)"
        return Outcome(fig, raw, f"{_fmt(p.get('ratio_steps'))} (steps/s)", held)

    return measure


def _processes_50hz(load: Loader) -> Outcome:
    d = load("scale")
    if d is None:
        return _none()
    held = (d.get("largest_n_under_1pct_misses") or {}).get("50.0") or (d.get("largest_n_under_1pct_misses") or {}).get(
        "50"
    )
    p = _point(d, agents=held, rate_hz=50.0) if held else None
    fig = f"largest N holding 50 Hz with < 1 % misses: {held or 'none'}"
    raw = f"{_fmt((p or {}).get('baseline_steps_per_s'))} steps/s" if p else "—"
    return Outcome(fig, raw, _fmt((p or {}).get("ratio_steps")), bool(held and held >= 30))


def _host(load: Loader) -> Outcome:
    d = load("host")
    row = next((h for h in (d or {}).get("hosts", []) if h.get("robots") == 100), None)
    if row is None:
        return _none()
    us = row.get("us_per_robot_per_tick")
    return Outcome(f"{_fmt(us, 'µs')} per robot per tick at B = 100", "no raw analogue (in-memory bus)", "", us <= 20)


def _latency(load: Loader) -> Outcome:
    d = load("latency")
    if d is None:
        return _none()
    rows = {r["figure"]: r for r in d.get("ratios", [])}
    p50, p99 = rows.get("one-way latency p50, N=12"), rows.get("one-way latency p99, N=12")
    if p50 is None or p99 is None:
        return _none("no N = 12 figure")
    fig = f"p50 {_fmt(p50['runtime'], 'ms')}, p99 {_fmt(p99['runtime'], 'ms')}"
    raw = f"p50 {_fmt(p50['baseline'], 'ms')}, p99 {_fmt(p99['baseline'], 'ms')}"
    met = (p50["ratio"] or 1e9) <= 1.5 and p99["runtime"] <= 2.0
    return Outcome(fig, raw, f"{_fmt(p50['ratio'])} (p50)", met)


def _lockstep(load: Loader) -> Outcome:
    d = load("lockstep")
    if d is None:
        return _none()
    procs, host = d.get("one_process_per_agent", {}), d.get("hosts_1x12", {})
    whole = d.get("whole_run_one_host")
    fig = f"{_fmt(procs.get('wall_ms_per_tick'), 'ms')} per tick (12 processes), "
    fig += f"{_fmt(host.get('wall_ms_per_tick'), 'ms')} (one host)"
    if whole:
        fig += f"; the whole {whole['duration_s']:g} s run in one host: {_fmt(whole['command_wall_s'], 's')}"
    base = d.get("baseline") or {}
    rings = base.get("ring") or {}
    ring12 = (rings.get("one_process_per_agent") or {}).get("wall_ms_per_tick")
    ring1 = (rings.get("hosts_1x12") or {}).get("wall_ms_per_tick")
    if rings:
        raw = f"raw ring {_fmt(ring12, 'ms')} (12 processes), {_fmt(ring1, 'ms')} (one)"
    else:  # results from before the ring baseline: the one-way hop only
        raw = f"one-way p50 {_fmt(base.get('floor_ms_per_tick'), 'ms')}"
    ratio = f"{_fmt(procs.get('ratio_tick'))} / {_fmt(host.get('ratio_tick'))}"
    met = (procs.get("wall_ms_per_tick") or 1e9) <= 2.0 and (host.get("wall_ms_per_tick") or 1e9) <= 0.5
    met = met and whole is not None and whole["command_wall_s"] < 60.0
    return Outcome(fig, raw, ratio, met)


def _lockstep_1000(load: Loader) -> Outcome:
    p = _point(load("scale-lockstep"), agents=1000)
    if p is None:
        return _none()
    ms = p.get("wall_ms_per_tick")
    return Outcome(
        f"{_fmt(ms, 'ms')} per tick (8 hosts, cells)",
        f"{_fmt(p.get('baseline_ms_per_tick'), 'ms')}",
        _fmt(p.get("ratio_tick")),
        ms is not None and ms <= 100.0,
    )


def _fastrt(load: Loader) -> Outcome:
    d = load("fastrt")
    if d is None:
        return _none()
    best = d.get("highest_rate_under_1pct_misses_hz")
    p = _point(d, rate_hz=500.0)
    fig = f"highest rate with < 1 % misses: {best or 'none tried'}"
    if p:
        fig += f"; 500 Hz: {_fmt(p.get('deadline_miss_pct'))} % misses, rms vs continuous {_fmt(p.get('rms_m'), 'm')}"
    r = (p or {}).get("ratio_steps")
    return Outcome(fig, f"{_fmt((p or {}).get('baseline_steps_per_s'))} steps/s", _fmt(r), bool(best and best >= 500))


TARGETS = [
    Target(
        "agents per process",
        "≥ 1000 agents at 20 Hz, < 1 % misses (hosts + cells)",
        "scale-cells",
        _scale(1000, 20.0, "scale-cells"),
    ),
    Target("agents per process, 50 Hz", "≥ 200 agents at 50 Hz", "scale-cells-50", _scale(200, 50.0, "scale-cells-50")),
    Target("one process per agent", "≥ 30 agents at 50 Hz, < 1 % misses", "scale", _processes_50hz),
    Target("per-robot cost in a host", "≤ 20 µs per robot per tick at B = 100", "host", _host),
    Target("exchange latency", "p50 ≤ 1.5× raw at N = 12, p99 ≤ 2 ms", "latency", _latency),
    Target(
        "lockstep thesis-6.4",
        "≤ 2 ms/tick (12 processes), ≤ 0.5 ms (one host), 60 s run < 1 min",
        "lockstep",
        _lockstep,
    ),
    Target("lockstep, 1000 agents", "≤ 100 ms per tick", "scale-lockstep", _lockstep_1000),
    Target("fast real time", "thesis-4.3.1 nominal gains ≥ 500 Hz, < 1 % misses, 3 processes", "fastrt", _fastrt),
]


def rows(load: Loader, limits: dict[str, str]) -> list[dict[str, str]]:
    out = []
    for t in TARGETS:
        o = t.measure(load)
        verdict = "not measured" if o.met is None else ("met" if o.met else "missed")
        out.append(
            {
                "target": f"{t.name}: {t.goal}",
                "bench": f"`{t.bench}` below",
                "measured": o.figure,
                "raw (same run)": o.raw or "—",
                "ratio": o.ratio or "—",
                "verdict": verdict,
                "what limits it": limits.get(t.name, ""),
            }
        )
    return out
