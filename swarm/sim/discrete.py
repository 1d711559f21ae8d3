"""Centralised simulator, discrete mode: the semantics the distributed lockstep mode shares.

t_k = k dt. At each t_k: perturbations due (first t_k >= t_p) displace their robots; every
input u_k is computed from all states at t_k; each plant is integrated exactly over
[t_k, t_{k+1}] with u_k held.
"""

from __future__ import annotations

import numpy as np

from swarm.graph import BoolArray, edge_list, range_graph
from swarm.plant import unicycle_step
from swarm.reference import desired_states
from swarm.scenario import RangeGraph, Scenario
from swarm.sim.run import Run
from swarm.sim.tick import formation_tick, tick_of


def graph_events(t: float, before: BoolArray | None, after: BoolArray) -> list[dict[str, object]]:
    """edge-added / edge-removed events between two adjacencies (robot ids 1-based)."""
    if before is None:
        before = np.zeros_like(after)
    out: list[dict[str, object]] = []
    for kind, adj in (("edge-added", after & ~before), ("edge-removed", before & ~after)):
        for i, j in edge_list(adj):
            out.append({"t": t, "kind": kind, "agents": [i + 1, j + 1]})
    return out


def simulate_discrete(scenario: Scenario) -> Run:
    n, dt, steps = scenario.size, scenario.dt_s, scenario.steps
    gains = scenario.formation_gains()
    limits = scenario.limits.actuator_limits()
    ref = scenario.reference
    times = np.arange(steps + 1) * dt
    des = desired_states(ref.trajectory, ref.shape, times, ref.heading)
    due: dict[int, list[tuple[int, float, float]]] = {}
    for p in scenario.perturbations:
        due.setdefault(tick_of(p.t_s, dt), []).append((p.agent - 1, p.dx_m, p.dy_m))

    run = Run.allocate(steps + 1, n)
    q = scenario.initial_states.copy()
    adjacency = gains.adjacency
    graph = scenario.graph
    previous: BoolArray | None = None
    for k in range(steps + 1):
        t = float(times[k])
        for idx, dx, dy in due.get(k, []):
            q[idx, 0] += dx
            q[idx, 1] += dy
            run.events.append({"t": t, "kind": "perturbation", "agents": [idx + 1], "dx_m": dx, "dy_m": dy})
        if isinstance(graph, RangeGraph):
            adjacency = range_graph(q[:, :2], graph.radius_m, graph.hysteresis_m, previous)
        assert adjacency is not None
        if previous is None or not np.array_equal(previous, adjacency):
            run.events.extend(graph_events(t, previous, adjacency))
        previous = adjacency
        r = formation_tick(scenario.law, gains, adjacency, limits, q, des.p[k], des.theta[k], des.v[k], des.omega[k])
        run.t[k] = t
        run.q[k] = q
        run.p_d[k], run.theta_d[k] = des.p[k], des.theta[k]
        run.e[k], run.theta_e[k] = r.e, r.theta_e
        run.v[k], run.omega[k] = r.v, r.omega
        run.v_applied[k], run.omega_applied[k] = r.v_applied, r.omega_applied
        run.adjacency[k] = adjacency
        q = unicycle_step(q, r.v_applied, r.omega_applied, dt)
    return run
