"""Real-time scale with one process per agent (or with hosts): rate held, misses, age, CPU, RSS.

swarm bench scale [--n 3 6 12 24 36 48] [--rates 50 20] [--duration 20] [--hosts 0] [--json FILE]

Each point runs the switching demo with N robots in realtime at the rate for the duration and
reads the agents' own loop statistics from the supervisor's summary; CPU and RSS are sampled from
/proc. The largest N that holds the rate with < 1 % deadline misses is reported per rate.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any

from swarm.bench.common import launch_and_measure, machine, write


def point(n: int, rate: float, duration: float, hosts: int) -> dict[str, Any]:
    args = ["-n", str(n), "--duration", str(duration), "--dt", str(1.0 / rate)]
    if hosts:
        args += ["--hosts", str(hosts)]
    with tempfile.TemporaryDirectory() as tmp:
        r = launch_and_measure(args, Path(tmp) / "run")
    loops = r["summary"].get("runtime", {}).get("loop", {})
    ticks = sum(v.get("ticks", 0) for v in loops.values()) or 1
    misses = sum(v.get("deadline_misses", 0) for v in loops.values())
    periods = [v["period_s"] for v in loops.values() if v.get("period_s")]
    ages = [v.get("nbr_age_p99_s", 0.0) for v in loops.values()]
    rx = [v.get("rx_rate_hz", 0.0) for v in loops.values()]
    per_agent = hosts == 0
    return {
        "agents": n,
        "rate_hz": rate,
        "hosts": hosts,
        "ok": r["returncode"] == 0 and len(loops) == n,
        "achieved_rate_hz": round(len(periods) / sum(periods), 2) if periods else None,
        "deadline_miss_pct": round(100.0 * misses / ticks, 3),
        "nbr_age_p99_ms": round(1e3 * max(ages), 1) if ages else None,
        "cpu_per_agent": round(r["cpu_fraction_per_process"] / (1 if per_agent else max(1, n // hosts)), 4),
        "rss_mib_per_process": round(r["rss_mib_per_process"], 1),
        "msgs_received_per_agent_s": round(sum(rx) / len(rx), 1) if rx else None,
    }


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="swarm bench scale")
    p.add_argument("--n", type=int, nargs="+", default=[3, 6, 12, 24, 36, 48])
    p.add_argument("--rates", type=float, nargs="+", default=[50.0, 20.0])
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--hosts", type=int, default=0, help="run the agents in this many processes (0: one each)")
    p.add_argument("--json")
    a = p.parse_args(argv)
    rows = []
    best: dict[str, int | None] = {}
    for rate in a.rates:
        best[str(rate)] = None
        for n in a.n:
            row = point(n, rate, a.duration, a.hosts)
            rows.append(row)
            print(row, flush=True)
            if row["ok"] and row["deadline_miss_pct"] < 1.0:
                best[str(rate)] = n
    write({"benchmark": "scale", "machine": machine(), "points": rows, "largest_n_under_1pct_misses": best}, a.json)
    return 0
