"""A host's whole realtime tick for B robots, without a network: the agent node's Python per robot.

swarm bench host [--batch 1 10 100 300] [--ticks 40] [--json FILE]

B robots of the lattice demo in one node (swarm/runtime/node/robots.py) over the in-memory bus, on a
fake clock: each tick takes in the B states published at the previous tick (through the bus, as
a host's robots hear each other), chooses every robot's neighbours at once, runs the core, and
publishes B states. What Zenoh adds (its threads, the sockets) is not in this figure; what the
in-memory bus adds (matching keys in Python, ~5 µs per state) is. The issue's target: <= 20 µs
per robot per tick at B = 100.

No raw baseline: this is the Python floor of a host's tick (compared with nothing).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from swarm.bench.common import machine, write


def host_tick(b: int, ticks: int, period_s: float = 0.05) -> dict[str, Any]:
    from swarm.runtime.bus import MemoryNetwork
    from swarm.runtime.clock import MissionClock, VirtualClock
    from swarm.runtime.node.agent import AgentOptions
    from swarm.runtime.node.peers import PeerTable
    from swarm.runtime.node.robots import Robots
    from swarm.runtime.protocol.admission import Inbound
    from swarm.runtime.protocol.formation import FormationView
    from swarm.runtime.protocol.keys import Keys
    from swarm.scenario.demo import lattice_demo

    s = lattice_demo(n=max(b, 2))
    clock = VirtualClock(10.0)
    mission = MissionClock(clock.now)
    mission.set_origin(0.0)
    peers = PeerTable()
    for i in range(1, b + 1):
        peers.joined(i)
    ids = list(range(1, b + 1))
    view = FormationView(s, 1, period_s, "realtime")
    r = Robots(MemoryNetwork().session(), Keys(s.formation), ids, view, AgentOptions(), mission, Inbound(), peers)
    r.declare(lambda fn, *a: fn(*a), lambda *a: None, clock.now)
    for k in range(5):  # warm up: every robot has heard the others
        r.realtime_tick(k, k * period_s)
        clock.advance(period_s)
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for k in range(5, 5 + ticks):
            r.realtime_tick(k, k * period_s)
            clock.advance(period_s)
        best = min(best, (time.perf_counter() - t0) / ticks)
    return {"robots": b, "ms_per_tick": round(best * 1e3, 3), "us_per_robot_per_tick": round(best / b * 1e6, 2)}


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="swarm bench host")
    p.add_argument("--batch", type=int, nargs="+", default=[1, 10, 100, 300], help="robots in the node (B)")
    p.add_argument("--ticks", type=int, default=40)
    p.add_argument("--json")
    a = p.parse_args(argv)
    if any(b < 1 for b in a.batch):
        p.error("every --batch must be at least 1")
    write({"benchmark": "host", "machine": machine(), "hosts": [host_tick(b, a.ticks) for b in a.batch]}, a.json)
    return 0


if __name__ == "__main__":
    import sys

    raise SystemExit(main(sys.argv[1:]))
