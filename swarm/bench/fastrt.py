"""Fast real time: the highest loop rate at which thesis-4.3.1 (nominal gains) runs live in 3
processes with < 1 % deadline misses.

swarm bench fastrt [--rates 200 333 500 1000] [--duration 10] [--baseline-s 3] [--json FILE]
(or python -m swarm.bench.fastrt ...)

Baseline, measured in the same invocation before each rate: 3 plain zenoh-python agents at that
rate in two processes (swarm bench baseline steps); ratio = the runtime's steps per second over
the baseline's, higher is better (1 = what plain Zenoh holds); their deadline misses side by side.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

from swarm.bench.common import launch_and_measure, loop_stats, machine, ratio, write
from swarm.bench.raw import add_baseline_flag, baseline_steps, misses_note, runtime_steps_per_s
from swarm.sim.validation import run_against_simulation

AGENTS = 3  # thesis-4.3.1's robots


def point(rate: float, duration: float, base: dict[str, Any] | None) -> dict[str, Any]:
    args = ["thesis-4.3.1", "--mode", "realtime", "--dt", str(1.0 / rate), "--duration", str(duration)]
    with tempfile.TemporaryDirectory() as tmp:
        r = launch_and_measure(args, Path(tmp) / "run")
        fid = run_against_simulation(Path(tmp) / "run", "continuous") if r["returncode"] == 0 else {}
    stats = loop_stats(r["summary"])
    final = r["summary"].get("metrics", {}).get("final_e_norm_m") or [float("nan")]
    ok = r["returncode"] == 0
    cmp = ratio(
        f"steps/s, N={AGENTS} at {rate:g} Hz",
        runtime_steps_per_s(stats) if ok else None,
        (base or {}).get("steps_per_s"),
        "higher",
        note=misses_note(stats["deadline_miss_pct"] if ok else None, base),
    )
    return (
        {
            "rate_hz": rate,
            "ok": ok,
            "deadline_miss_pct": stats["deadline_miss_pct"],
            "achieved_rate_hz": stats["achieved_rate_hz"],
            "cpu_per_agent": round(r["cpu_fraction_per_process"], 3),
            "final_max_e_m": max(final),
            "rms_m": fid.get("rms_m"),  # distance to the continuous simulation on the same grid
            "max_m": fid.get("max_m"),
            "steps_per_s": cmp["runtime"],
            "baseline_steps_per_s": cmp["baseline"],
            "baseline_miss_pct": (base or {}).get("deadline_miss_pct"),
            "ratio_steps": cmp["ratio"],
            "vs_baseline": cmp,
        }
        | ({} if ok else {"output_tail": r["output_tail"][-600:]})
    )


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="swarm bench fastrt")
    p.add_argument("--rates", type=float, nargs="+", default=[200.0, 333.0, 500.0, 1000.0])
    p.add_argument("--duration", type=float, default=10.0)
    add_baseline_flag(p)
    p.add_argument("--json")
    a = p.parse_args(argv)
    rows, baselines = [], []
    for rate in a.rates:
        base = baseline_steps(AGENTS, rate, a.baseline_s)
        baselines.append(base)
        rows.append(point(rate, a.duration, base))
        print(rows[-1], flush=True)
    held = [r["rate_hz"] for r in rows if r["ok"] and r["deadline_miss_pct"] < 1.0]
    write(
        {
            "benchmark": "fastrt",
            "machine": machine(),
            "points": rows,
            "highest_rate_under_1pct_misses_hz": max(held) if held else None,
            "baseline": {"steps": baselines},
            "ratios": [r.pop("vs_baseline") for r in rows],
        },
        a.json,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
