"""Scale: realtime rate held (or lockstep speed) against formation size, processes and key space.

swarm bench scale [--n 3 6 12 24 36 48] [--rates 50 20] [--duration 20]
                  [--scenario demo-switching|demo-lattice] [--per-host K] [--cell M]
                  [--mode realtime|lockstep] [--allow CONDITION ...] [--baseline-s 3] [--json FILE]
(or python -m swarm.bench.scale ...)

Each point launches the generated demo with N robots (one process per agent, or K agents per
`swarm host` process with --per-host) and reads the agents' own loop statistics from the
supervisor's summary: achieved rate, deadline misses, neighbour-data age p99, states received per
agent per second; CPU and RSS are sampled with psutil. Lockstep points report simulated seconds
per wall second and wall time per tick instead, the run timed from the supervisor's
"run-started" to its "stopped" event. The largest N that holds the rate with < 1 % misses is
reported per rate.

Baseline, measured in the same invocation: before each realtime point, the raw Zenoh baseline at
the same N and rate (swarm bench baseline steps, --baseline-s seconds: N plain zenoh-python
agents, one process each when the runtime runs one process per agent, else in two processes);
the ratio is the runtime's steps per second (achieved rate × agents) over the baseline's, higher
is better (1 = what plain Zenoh holds). Lockstep points are compared with the raw ping-pong
round trip (LOCKSTEP_HOPS one-way hops per tick), lower is better.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from swarm.bench.common import launch_and_measure, loop_stats, machine, ratio, write
from swarm.bench.raw import (
    add_baseline_flag,
    baseline_pingpong,
    baseline_steps,
    lockstep_floor_ms,
    misses_note,
    runtime_steps_per_s,
)


def point(n: int, rate: float, a: argparse.Namespace, base: dict[str, Any] | None) -> dict[str, Any]:
    """One run of N agents at rate Hz; base is the raw baseline to compare it with (steps or ping-pong)."""
    hosts = math.ceil(n / a.per_host) if a.per_host else 0
    args = [a.scenario, "-n", str(n), "--duration", str(a.duration), "--dt", str(1.0 / rate), "--mode", a.mode]
    args += ["--hosts", str(hosts)] if hosts else []
    args += ["--cell", str(a.cell)] if a.cell else []
    args += ["--allow", *a.allow] if a.allow else []
    with tempfile.TemporaryDirectory() as tmp:
        r = launch_and_measure(args, Path(tmp) / "run", timeout=a.timeout)
    stats = loop_stats(r["summary"])
    row: dict[str, Any] = {
        "agents": n,
        "mode": a.mode,
        "rate_hz": rate,
        "processes": hosts or n,
        "cell_m": a.cell,
        "ok": r["returncode"] == 0 and stats["loops"] == n,
        "cpu_per_agent": round(r["cpu_fraction_per_process"] * (hosts or n) / n, 4),
        "rss_mib_per_process": round(r["rss_mib_per_process"], 1),
    }
    if a.mode == "lockstep":
        run_wall = r["run_s"] if r["returncode"] == 0 else float("nan")
        ticks = r["summary"].get("runtime", {}).get("ticks_recorded", 0)
        row |= {
            "sim_s_per_wall_s": round(a.duration / run_wall, 4),
            "wall_ms_per_tick": round(1e3 * run_wall / ticks, 2) if ticks else None,
        }
        cmp = ratio(f"lockstep ms per tick, N={n}", row["wall_ms_per_tick"], lockstep_floor_ms(base), "lower", "ms")
        row |= {"baseline_ms_per_tick": cmp["baseline"], "ratio_tick": cmp["ratio"]}
    else:
        row |= {k: v for k, v in stats.items() if k != "loops"}
        row["steps_per_s"] = runtime_steps_per_s(stats) if row["ok"] else None
        note = misses_note(row.get("deadline_miss_pct") if row["ok"] else None, base)
        raw = (base or {}).get("steps_per_s")
        cmp = ratio(f"steps/s, N={n} at {rate:g} Hz", row["steps_per_s"], raw, "higher", note=note)
        row |= {
            "baseline_steps_per_s": cmp["baseline"],
            "baseline_miss_pct": (base or {}).get("deadline_miss_pct"),
            "ratio_steps": cmp["ratio"],
        }
    row["vs_baseline"] = cmp
    if not row["ok"]:
        row["output_tail"] = r["output_tail"][-600:]
    return row


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="swarm bench scale")
    p.add_argument("--n", type=int, nargs="+", default=[3, 6, 12, 24, 36, 48])
    p.add_argument("--rates", type=float, nargs="+", default=[50.0, 20.0])
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--scenario", default="demo-switching", choices=["demo-switching", "demo-lattice"])
    p.add_argument("--per-host", type=int, default=0, help="agents per `swarm host` process (0: one process each)")
    p.add_argument("--cell", type=float, default=None, help="range-partitioned keys with cells of this side [m]")
    p.add_argument("--mode", default="realtime", choices=["realtime", "lockstep"])
    p.add_argument("--timeout", type=float, default=1800.0)
    p.add_argument("--allow", nargs="*", metavar="CONDITION", help="conditions the larger demos may break")
    add_baseline_flag(p)
    p.add_argument("--json")
    a = p.parse_args(argv)
    # Hundreds of agents take longer than the supervisor's default 60 s to join.
    os.environ.setdefault("SWARM_JOIN_TIMEOUT", "600")
    rows = []
    best: dict[str, int | None] = {}
    pingpong = baseline_pingpong(a.baseline_s) if a.mode == "lockstep" else None
    baselines: list[dict[str, Any]] = []
    for rate in a.rates:
        best[str(rate)] = None
        for n in a.n:
            # One process per agent: the raw agents one per process too (every state to every
            # process, as in the switching demo); hosts: the raw baseline's two processes.
            procs = 2 if a.per_host else n
            base = pingpong if a.mode == "lockstep" else baseline_steps(n, rate, a.baseline_s, procs)
            if base is not None and a.mode != "lockstep":
                baselines.append(base)
            row = point(n, rate, a, base)
            rows.append(row)
            print(row, flush=True)
            if row["ok"] and row.get("deadline_miss_pct", 0.0) < 1.0:
                best[str(rate)] = n
    settings = {k: getattr(a, k) for k in ("scenario", "per_host", "cell", "mode", "duration", "allow")}
    result: dict[str, Any] = {"benchmark": "scale", "machine": machine(), "settings": settings, "points": rows}
    result["largest_n_ok" if a.mode == "lockstep" else "largest_n_under_1pct_misses"] = best
    result["baseline"] = {"pingpong": pingpong} if a.mode == "lockstep" else {"steps": baselines}
    result["ratios"] = [r.pop("vs_baseline") for r in rows]
    write(result, a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
