"""Scale: realtime rate held (or lockstep speed) against formation size, processes and key space.

swarm bench scale [--n 3 6 12 24 36 48] [--rates 50 20] [--duration 20]
                  [--scenario demo-switching|demo-lattice] [--per-host K] [--cell M]
                  [--mode realtime|lockstep] [--allow CONDITION ...] [--json FILE]

Each point launches the generated demo with N robots (one process per agent, or K agents per
`swarm host` process with --per-host) and reads the agents' own loop statistics from the
supervisor's summary: achieved rate, deadline misses, neighbour-data age p99, states received per
agent per second; CPU and RSS are sampled from /proc. Lockstep points report simulated seconds
per wall second and wall time per tick instead. The largest N that holds the rate with < 1 %
misses is reported per rate.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path
from typing import Any

from swarm.bench.common import launch_and_measure, machine, write
from swarm.bench.lockstep import _run_seconds


def point(n: int, rate: float, a: argparse.Namespace) -> dict[str, Any]:
    hosts = math.ceil(n / a.per_host) if a.per_host else 0
    args = [a.scenario, "-n", str(n), "--duration", str(a.duration), "--dt", str(1.0 / rate), "--mode", a.mode]
    args += ["--hosts", str(hosts)] if hosts else []
    args += ["--cell", str(a.cell)] if a.cell else []
    args += ["--allow", *a.allow] if a.allow else []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        r = launch_and_measure(args, out, timeout=a.timeout)
        log = out / "logs" / "supervisor.log"
        run_wall = _run_seconds(log.read_text()) if r["returncode"] == 0 else float("nan")
    loops = r["summary"].get("runtime", {}).get("loop", {})
    row: dict[str, Any] = {
        "agents": n,
        "mode": a.mode,
        "rate_hz": rate,
        "processes": hosts or n,
        "cell_m": a.cell,
        "ok": r["returncode"] == 0 and len(loops) == n,
        "cpu_per_agent": round(r["cpu_fraction_per_process"] * (hosts or n) / n, 4),
        "rss_mib_per_process": round(r["rss_mib_per_process"], 1),
    }
    rx = [v.get("rx_rate_hz", 0.0) for v in loops.values()]
    if a.mode == "lockstep":
        ticks = r["summary"].get("runtime", {}).get("ticks_recorded", 0)
        row |= {
            "sim_s_per_wall_s": round(a.duration / run_wall, 4),
            "wall_ms_per_tick": round(1e3 * run_wall / ticks, 2) if ticks else None,
        }
        if not row["ok"]:
            row["output_tail"] = r["output_tail"][-600:]
        return row
    ticks = sum(v.get("ticks", 0) for v in loops.values()) or 1
    misses = sum(v.get("deadline_misses", 0) for v in loops.values())
    periods = [v["period_s"] for v in loops.values() if v.get("period_s")]
    ages = [v.get("nbr_age_p99_s", 0.0) for v in loops.values()]
    row |= {
        "achieved_rate_hz": round(len(periods) / sum(periods), 2) if periods else None,
        "deadline_miss_pct": round(100.0 * misses / ticks, 3),
        "nbr_age_p99_ms": round(1e3 * max(ages), 1) if ages else None,
        "msgs_received_per_agent_s": round(sum(rx) / len(rx), 1) if rx else None,
    }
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
    p.add_argument("--json")
    a = p.parse_args(argv)
    # Hundreds of agents take longer than the supervisor's default 60 s to join.
    os.environ.setdefault("SWARM_JOIN_TIMEOUT", "600")
    rows = []
    best: dict[str, int | None] = {}
    for rate in a.rates:
        best[str(rate)] = None
        for n in a.n:
            row = point(n, rate, a)
            rows.append(row)
            print(row, flush=True)
            if row["ok"] and row.get("deadline_miss_pct", 0.0) < 1.0:
                best[str(rate)] = n
    settings = {k: getattr(a, k) for k in ("scenario", "per_host", "cell", "mode", "duration", "allow")}
    result = {"benchmark": "scale", "machine": machine(), "settings": settings, "points": rows}
    result["largest_n_ok" if a.mode == "lockstep" else "largest_n_under_1pct_misses"] = best
    write(result, a.json)
    return 0
