"""Lockstep, partitioned keys: the robots a node's B robots wait for, all at once, equal the
per-robot rule (swarm/runtime/node/reach.py) on random peer tables."""

from __future__ import annotations

import numpy as np
import pytest

from swarm.runtime.node.peers import PeerTable
from swarm.runtime.node.reach import lockstep_required, required_in_cells
from swarm.runtime.protocol.formation import FormationView
from swarm.runtime.protocol.messages import AgentState
from swarm.settings import resolve


def _state(agent: int, seq: int, tick: int, xy: tuple[float, float], dt: float) -> AgentState:
    return AgentState(
        agent=agent, seq=seq, tick=tick, t=max(tick, 0) * dt, x=xy[0], y=xy[1], theta=0.0, e_x=0.0, e_y=0.0, theta_e=0.0
    )


@pytest.mark.parametrize("k", [0, 1, 2, 3, 7])
def test_all_robots_at_once_wait_for_exactly_what_each_would_alone(k: int) -> None:
    scenario = resolve({"scenario": "demo-lattice", "n": "64", "cell": "1"}).run_scenario()
    view = FormationView(scenario, 1, 0.05, "lockstep")
    rng = np.random.default_rng(k)
    n = scenario.size
    start = np.array([r.initial[:2] for r in scenario.robots])
    for _ in range(10):
        peers = PeerTable()
        for j in range(1, n + 1):
            if rng.random() < 0.9:
                peers.joined(j)
            if rng.random() < 0.15:
                continue  # never heard: its scenario start counts
            last = int(rng.integers(-1, k + 1))  # a hello (-1), an old state, or tick k itself
            for tick in range(max(-1, last - 2), last + 1):
                drift = rng.normal(0.0, 0.3, 2) if tick >= 0 else 0.0
                xy = start[j - 1] + drift
                peers.accept(_state(j, tick + 2, tick, (float(xy[0]), float(xy[1])), 0.05))
        ids = sorted(rng.choice(np.arange(1, n + 1), 12, replace=False).tolist())
        xy = start[np.array(ids) - 1] + rng.normal(0.0, 0.3, (len(ids), 2))
        jumps = {int(a): float(rng.uniform(0, 0.5)) for a in rng.choice(np.arange(1, n + 1), 4)}
        got = required_in_cells(ids, k, xy, jumps, view, peers)
        for b, i in enumerate(ids):
            want = lockstep_required(i, k, (float(xy[b, 0]), float(xy[b, 1])), jumps, view, peers)
            assert got[b] == want, (i, got[b] ^ want)
