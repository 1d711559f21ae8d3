"""Where a tick's time goes in the pure core: swarm.core.step.FormationCore for B robots at once.

swarm bench tick [-n 100] [--batch 1 100] [--json FILE]

The lattice demo with N robots; a core for B of them (B = 1: one agent; B = N: a host, or the
simulator) runs the tick's halves as every runner does: `observe(t, q)` (desired states and own
errors), the neighbour slots from each robot's range neighbours' errors (`Neighbours.from_lists`),
and `act(obs, neighbours, dt)` (the law, the limits, the exact plant step). Each is timed alone
and reported in µs per tick and µs per robot per tick. No Zenoh, no event loop: this is the
Python floor under every runner. Decoding one received state (the per-message cost an agent adds
per neighbour heard) is timed alongside.

No raw baseline: these figures are the Python floor itself (compared with nothing).
"""

from __future__ import annotations

import argparse
import sys
import timeit
from collections.abc import Callable
from typing import Any

import numpy as np

from swarm.bench.common import machine, sample_state, write


def _us(fn: Callable[[], object], repeat: int) -> float:
    """Best of 3 runs of `repeat` calls, in µs per call."""
    return min(timeit.repeat(fn, number=repeat, repeat=3)) / repeat * 1e6


def batch(n: int, b: int, repeat: int) -> dict[str, Any]:
    """Time one tick of a core for b robots of the n-robot lattice, neighbours by range."""
    from swarm.core.graph import range_graph
    from swarm.core.step import Neighbours
    from swarm.scenario.demo import lattice_demo

    s = lattice_demo(n)
    q_all = np.array([r.initial for r in s.robots], dtype=float)
    radius = getattr(s.graph, "radius_m", 0.0)
    adj = range_graph(q_all[:, :2], radius, getattr(s.graph, "hysteresis_m", 0.0))
    t = 1.0
    everyone = s.core().observe(t, q_all)  # what the neighbours would have published
    # The b robots nearest the lattice's centre: B = 1 is an interior robot with a full neighbourhood.
    mine = sorted(np.argsort(np.linalg.norm(q_all[:, :2] - q_all[:, :2].mean(axis=0), axis=1), kind="stable")[:b])
    core = s.core([int(i) for i in mine])
    q = q_all[mine].copy()
    obs = core.observe(t, q)
    e, th = everyone.e, everyone.theta_e
    lists = [[(int(j), float(e[j, 0]), float(e[j, 1]), float(th[j])) for j in np.flatnonzero(adj[i])] for i in mine]
    nbrs = Neighbours.from_lists(lists)
    stages = {
        "observe": _us(lambda: core.observe(t, q), repeat),
        "neighbour_slots": _us(lambda: Neighbours.from_lists(lists), repeat),
        "act": _us(lambda: core.act(obs, nbrs, s.dt_s), repeat),
    }
    stages["tick"] = sum(stages.values())
    return {
        "robots_in_core": b,
        "neighbours_per_robot": round(float(np.mean([len(r) for r in lists])), 2),
        "us_per_tick": {k: round(v, 1) for k, v in stages.items()},
        "us_per_robot_per_tick": {k: round(v / b, 2) for k, v in stages.items()},
    }


def decode_one_state_us(repeat: int) -> float:
    from swarm.runtime.protocol.messages import AgentState, Decoder, encode

    dec, payload = Decoder(AgentState), encode(sample_state())
    return round(_us(lambda: dec.decode(payload), repeat), 2)


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="swarm bench tick")
    p.add_argument("-n", type=int, default=100, help="robots in the lattice formation")
    p.add_argument("--batch", type=int, nargs="+", default=[1, 100], help="robots per core (B)")
    p.add_argument("--repeat", type=int, default=2000, help="calls per timing (B = 1; fewer for larger B)")
    p.add_argument("--json")
    a = p.parse_args(argv)
    if any(not 1 <= b <= a.n for b in a.batch):
        p.error(f"every --batch must lie in 1..{a.n}")
    result = {
        "benchmark": "tick",
        "machine": machine(),
        "scenario": "demo-lattice",
        "robots": a.n,
        "batches": [batch(a.n, b, max(20, a.repeat // b)) for b in a.batch],
        "decode_one_state_us": decode_one_state_us(a.repeat * 10),
    }
    write(result, a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
