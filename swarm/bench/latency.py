"""Exchange latency: agent-to-neighbour state delivery in the runtime vs a raw Zenoh ping-pong.

swarm bench latency [--duration 20] [--n 3 12] [--baseline-s 5] [--json FILE]
(or python -m swarm.bench.latency ...)

Runtime: the switching demo in realtime at 50 Hz with N = 3 and 12 agents, 20 s; each agent
measures the delivery latency of every neighbour state it receives (mission time at receipt
minus the sender's mission time at its put; mission clocks agree to about 0.1 ms) and reports
p50 and p99 of its recent samples. Baseline, measured in the same invocation before the runs:
two plain zenoh-python processes on swarm's loopback peer config, one echoing the other's puts
of one AgentState's size (swarm bench baseline pingpong); one-way = round trip / 2. Ratio =
runtime / raw, lower is better.

Since realtime agents take states in from a Zenoh channel drained at their tick (not on arrival),
their "receipt" is the tick that takes the state in: the runtime figure is then put-to-use (wire
latency plus the wait for the next tick, up to one period), not wire latency alone. So it is also
compared with what plain Zenoh gives for the same thing: the neighbour data age at the tick of
the raw steps baseline (swarm bench baseline steps) at the same N and rate, drained the same way.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

from swarm.bench.common import launch_and_measure, machine, payload_size, ratio, write
from swarm.bench.raw import add_baseline_flag, baseline_pingpong, baseline_steps

RATE_HZ = 50.0


def runtime_latency(n: int, duration: float) -> dict[str, Any]:
    args = ["-n", str(n), "--duration", str(duration), "--dt", str(1.0 / RATE_HZ)]
    with tempfile.TemporaryDirectory() as tmp:
        r = launch_and_measure(args, Path(tmp) / "run")
    loops = r["summary"].get("runtime", {}).get("loop", {})
    p50 = [v["rx_latency_p50_s"] for v in loops.values() if v.get("rx_latency_p50_s")]
    p99 = [v["rx_latency_p99_s"] for v in loops.values() if v.get("rx_latency_p99_s")]
    return {
        "agents": n,
        "p50_ms": 1e3 * statistics.median(p50) if p50 else None,
        "p99_ms": 1e3 * max(p99) if p99 else None,
        "returncode": r["returncode"],
    } | ({} if r["returncode"] == 0 else {"output_tail": r["output_tail"][-600:]})


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="swarm bench latency")
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--n", type=int, nargs="+", default=[3, 12], help="formation sizes")
    add_baseline_flag(p, default=5.0)
    p.add_argument("--json")
    a = p.parse_args(argv)
    size = payload_size()
    raw = baseline_pingpong(a.baseline_s) or {}
    rows, ages = [], []
    for n in a.n:
        ages.append(baseline_steps(n, RATE_HZ, a.baseline_s) or {})
        rows.append(runtime_latency(n, a.duration))
    ratios = []
    for row, age in zip(rows, ages, strict=True):
        for q in ("p50", "p99"):
            r = ratio(f"one-way latency {q}, N={row['agents']}", row[f"{q}_ms"], raw.get(f"{q}_ms"), "lower", "ms")
            row[f"baseline_{q}_ms"], row[f"ratio_{q}"] = r["baseline"], r["ratio"]
            ratios.append(r)
        for q in ("p50", "p99"):
            r = ratio(
                f"put-to-use {q} vs raw state age at the tick, N={row['agents']}",
                row[f"{q}_ms"],
                age.get(f"nbr_age_{q}_ms"),
                "lower",
                "ms",
            )
            row[f"baseline_age_{q}_ms"], row[f"ratio_age_{q}"] = r["baseline"], r["ratio"]
            ratios.append(r)
    result = {
        "benchmark": "latency",
        "machine": machine(),
        "payload_bytes": size,
        "rate_hz": RATE_HZ,
        "baseline": raw,
        "baseline_steps": ages,
        "runtime": rows,
        "ratios": ratios,
    }
    write(result, a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
