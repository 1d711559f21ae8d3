"""The raw baseline measured inside each runtime benchmark's own invocation (a short run of
swarm/bench/baseline.py's figures at the same N and rate), and what the ratios are read beside.
"""

from __future__ import annotations

import argparse
from typing import Any

from swarm.bench.baseline import pingpong, ring, steps
from swarm.bench.common import payload_size

#: Seconds of raw baseline per figure measured inside a runtime benchmark (its --baseline-s).
BASELINE_S = 3.0
#: One-way hops on a lockstep tick's critical path: a robot's state to its neighbours (the supervisor
#: grants windows of ticks ahead and records the states off the path). Its floor: raw one-way.
LOCKSTEP_HOPS = 1


def add_baseline_flag(p: argparse.ArgumentParser, default: float = BASELINE_S) -> None:
    p.add_argument(
        "--baseline-s",
        type=float,
        default=default,
        metavar="S",
        help=f"seconds of raw Zenoh baseline measured in this invocation per figure (default {default:g}; 0: none)",
    )


def baseline_pingpong(seconds: float = BASELINE_S) -> dict[str, Any] | None:
    """Raw ping-pong between two processes (one AgentState's size) for about `seconds`; None if seconds <= 0."""
    if seconds <= 0:
        return None
    try:
        return pingpong(samples=max(100, int(200 * seconds)), rate=200.0, size=payload_size())
    except RuntimeError as exc:
        return {"error": str(exc)}


def baseline_ring(processes: int, seconds: float = BASELINE_S) -> dict[str, Any] | None:
    """Raw lockstep of 12 agents on a ring in `processes` processes (swarm bench baseline ring),
    about `seconds` of ticks after a warm-up; None if seconds <= 0."""
    if seconds <= 0:
        return None
    ticks = max(500, int(1000 * seconds))  # ~1 ms per tick over 12 processes
    try:
        return ring(12, processes, ticks=ticks, warmup_ticks=200, size=payload_size())
    except RuntimeError as exc:
        return {"error": str(exc)}


def baseline_steps(n: int, rate: float, seconds: float = BASELINE_S, processes: int = 2) -> dict[str, Any] | None:
    """Raw N agents at rate Hz in `processes` processes (n: one per agent) for `seconds` (after 1 s
    of warm-up); None if seconds <= 0."""
    if seconds <= 0:
        return None
    try:
        return steps(n, rate, seconds=seconds, warmup=1.0, size=payload_size(), processes=min(processes, n))
    except RuntimeError as exc:
        return {"error": str(exc)}


def lockstep_floor_ms(pingpong: dict[str, Any] | None) -> float | None:
    """The raw floor of one lockstep tick: one-way p50 × LOCKSTEP_HOPS."""
    one_way = (pingpong or {}).get("p50_ms")
    return one_way * LOCKSTEP_HOPS if one_way else None


def misses_note(runtime_pct: float | None, baseline: dict[str, Any] | None) -> str:
    """Both deadline-miss rates, to read beside a steps-per-second ratio."""
    return f"deadline misses {runtime_pct} % vs raw {(baseline or {}).get('deadline_miss_pct')} %"


def runtime_steps_per_s(stats: dict[str, Any]) -> float | None:
    """Agent steps per second over a realtime run (loop_stats): the agents' rate times their number."""
    rate, loops = stats.get("achieved_rate_hz"), stats.get("loops", 0)
    return round(rate * loops, 1) if rate and loops else None
