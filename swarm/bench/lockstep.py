"""Lockstep speed: thesis-6.4 over Zenoh (12 processes, and agents in hosts) vs the simulator.

swarm bench lockstep [--duration 5] [--whole] [--baseline-s 3] [--json FILE]
(or python -m swarm.bench.lockstep ...)

Simulated seconds per wall second and wall time per tick, measured in the same run. The
duration is shorter than the scenario's 60 s by default (the rate is steady after start-up);
pass --duration 60 for the whole run. Start-up (process launch, joining) is excluded: the run
is timed from the supervisor's "run-started" event to its "stopped" event, as they arrive here.

Baselines, measured in the same invocation: the raw lockstep ring in the same process layout
(swarm bench baseline ring: 12 plain zenoh-python agents, each putting its tick-k state and
waiting for its two neighbours', in 12, 2 and 1 processes): ratio_tick = wall time per tick /
the ring's, lower is better. And the raw ping-pong between two processes (swarm bench baseline
pingpong): a networked lockstep tick has LOCKSTEP_HOPS = 1 one-way hop on its critical path (a
robot's state to its neighbours: the supervisor grants windows of ticks and records off the path),
so one one-way latency is the floor of a tick with no CPU contention (ratio_hop).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from swarm.bench.common import launch_and_measure, machine, ratio, write
from swarm.bench.raw import LOCKSTEP_HOPS, add_baseline_flag, baseline_pingpong, baseline_ring, lockstep_floor_ms

#: The runs measured and their processes (the raw ring runs in the same layout).
LAYOUTS = {"one_process_per_agent": 12, "hosts_2x6": 2, "hosts_1x12": 1}


def distributed(duration: float, hosts: int) -> dict[str, Any]:
    args = ["thesis-6.4", "--mode", "lockstep", "--duration", str(duration)]
    if hosts:
        args += ["--hosts", str(hosts)]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        r = launch_and_measure(args, out)
    wall = r["run_s"]
    ticks = r["summary"]["runtime"]["ticks_recorded"]
    return {
        "processes": hosts or 12,
        "agents_per_process": 12 // hosts if hosts else 1,
        "sim_s_per_wall_s": round(duration / wall, 4),
        "wall_ms_per_tick": round(1e3 * wall / ticks, 3),
        "ticks": ticks,
    }


def whole_run(hosts: int) -> dict[str, Any]:
    """The scenario's whole duration in one command (`swarm launch thesis-6.4 --mode lockstep
    --hosts 1`), timed from the command's start to its exit (start-up and writing included)."""
    from swarm.scenario import load_scenario

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        r = launch_and_measure(["thesis-6.4", "--mode", "lockstep", "--hosts", str(hosts)], Path(tmp) / "run")
        wall = time.perf_counter() - t0
    return {
        "duration_s": load_scenario("thesis-6.4").duration_s,
        "hosts": hosts,
        "command_wall_s": round(wall, 2),
        "run_s": round(r["run_s"], 2),
        "ticks": r["summary"]["runtime"]["ticks_recorded"],
    }


def centralised(duration: float) -> dict[str, Any]:
    from swarm.scenario import load_scenario
    from swarm.sim import simulate

    s = load_scenario("thesis-6.4").replace(duration_s=duration)
    t0 = time.perf_counter()
    run = simulate(s)
    wall = time.perf_counter() - t0
    return {
        "sim_s_per_wall_s": round(duration / wall, 3),
        "wall_ms_per_tick": round(1e3 * wall / run.t.size, 4),
        "ticks": int(run.t.size),
    }


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="swarm bench lockstep")
    p.add_argument("--duration", type=float, default=5.0)
    p.add_argument("--whole", action="store_true", help="also time the whole 60 s run in one host, end to end")
    add_baseline_flag(p)
    p.add_argument("--json")
    a = p.parse_args(argv)
    pingpong = baseline_pingpong(a.baseline_s)
    floor = lockstep_floor_ms(pingpong)
    rings = {name: baseline_ring(procs, a.baseline_s) for name, procs in LAYOUTS.items()}
    result: dict[str, Any] = {
        "benchmark": "lockstep",
        "machine": machine(),
        "scenario": "thesis-6.4",
        "dt_s": 0.001,
        "duration_s": a.duration,
        "centralised": centralised(a.duration),
        "one_process_per_agent": distributed(a.duration, 0),
        "hosts_2x6": distributed(a.duration, 2),
        "hosts_1x12": distributed(a.duration, 1),
    }
    if a.whole:
        result["whole_run_one_host"] = whole_run(1)
    result["baseline"] = {
        "pingpong": pingpong,
        "hops_per_tick": LOCKSTEP_HOPS,
        "floor_ms_per_tick": floor,
        "ring": rings,
    }
    result["ratios"] = []
    for name, procs in LAYOUTS.items():
        ms = result[name]["wall_ms_per_tick"]
        raw = (rings[name] or {}).get("wall_ms_per_tick")
        r = ratio(f"lockstep ms per tick, {name}, vs the raw ring in {procs} processes", ms, raw, "lower", "ms")
        result[name]["ratio_tick"] = r["ratio"]
        result["ratios"].append(r)
        hop = ratio(f"lockstep ms per tick, {name}, vs one one-way hop", ms, floor, "lower", "ms")
        result[name]["ratio_hop"] = hop["ratio"]
        result["ratios"].append(hop)
    write(result, a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
