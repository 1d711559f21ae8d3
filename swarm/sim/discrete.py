"""Centralised simulator, discrete mode: the semantics the distributed lockstep mode shares.

t_k = k dt. At each t_k: perturbations due (first t_k >= t_p) displace their robots; every
input u_k is computed from all states at t_k; each plant is integrated exactly over
[t_k, t_{k+1}] with u_k held. The tick is swarm.core.step's, with B = N and every state visible;
a formation with car-likes does its two exchanges at t_k (the speeds and error rates first, then
the steering), and the safety filter, if the scenario has one, sees every other robot's position.
A law that fails at t_k (a plug-in that raises or returns non-finite inputs) halts its robot from
t_k on; a "law_failed" event records it (law_failed_events).
"""

from __future__ import annotations

import numpy as np

from swarm.core.graph import BoolArray
from swarm.core.run import Run
from swarm.core.step import FormationCore
from swarm.scenario import Scenario
from swarm.sim.boundary import act_all, at_tick_boundary


def law_failed_events(core: FormationCore) -> list[dict[str, object]]:
    """The core's law failures since the last call as "law_failed" events (robot ids, 1-based)."""
    return [
        {"t": f.t, "kind": "law_failed", "agents": [f.index + 1], "law": f.law, "reason": f.reason}
        for f in core.drain_failures()
    ]


def simulate_discrete(scenario: Scenario) -> Run:
    n, dt, steps = scenario.size, scenario.dt_s, scenario.steps
    core = scenario.core()
    fixed = scenario.formation_gains().adjacency
    due = scenario.displacements()
    run = Run.allocate(steps + 1, n, core.state_width, scenario.safety is not None)
    q = scenario.initial_full_states.copy()  # (N, W): the poses, and phi or (v, omega) if the plants have them
    previous: BoolArray | None = None
    des = core.desired(np.arange(steps + 1) * dt)  # the reference over the whole grid, in one call
    for k in range(steps + 1):
        t = k * dt
        adjacency = at_tick_boundary(t, q, due.get(k, []), scenario.graph, fixed, previous, run.events)
        previous = adjacency
        obs = core.observe(t, q, des, k)
        cmd = act_all(core, obs, adjacency, dt)
        run.events.extend(law_failed_events(core))
        run.record(k, obs, cmd, adjacency)
        assert cmd.q_next is not None  # act predicts by default
        q = cmd.q_next
    run.finish()
    return run
