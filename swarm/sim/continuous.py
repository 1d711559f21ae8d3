"""Centralised simulator, continuous mode: a high-accuracy reference solution.

The closed loop (4.1) with the law evaluated continuously is integrated by DOP853 (rtol 1e-12,
atol 1e-13), restarted at every perturbation and every breakpoint of the reference (where
omega_vc^d may jump), and sampled on the output grid t_k = k dt. A range graph switches where a
pair distance crosses its threshold, located as an integration event (swarm.sim.events), so the
result does not depend on dt; the inputs recorded at t_k use the graph in force at t_k.
"""

from __future__ import annotations

import numpy as np

from swarm.core.geometry import FloatArray, wrap_angle
from swarm.core.graph import BoolArray
from swarm.core.plant import unicycle_rate
from swarm.core.run import Run
from swarm.scenario import RangeGraph, Scenario
from swarm.sim.boundary import at_tick_boundary
from swarm.sim.events import ATOL, RTOL, integrate

__all__ = ["ATOL", "RTOL", "simulate_continuous"]


def simulate_continuous(scenario: Scenario) -> Run:
    n, dt, steps = scenario.size, scenario.dt_s, scenario.steps
    core = scenario.core()
    fixed = scenario.formation_gains().adjacency
    ref = scenario.reference
    times = np.arange(steps + 1) * dt
    graph = scenario.graph
    ranged = graph if isinstance(graph, RangeGraph) else None

    def rhs(t: float, x: FloatArray, adjacency: BoolArray) -> FloatArray:
        q = x.reshape(n, 3)
        obs = core.observe(t, q)
        _, _, v, omega = core.inputs(obs, core.all_visible(obs, adjacency))
        return unicycle_rate(q, v, omega).ravel()

    # The integration restarts at perturbation ticks and at the reference's breakpoints.
    perturb_at = scenario.displacements()
    restart = {0, *perturb_at}
    stops = sorted(
        {float(times[k]) for k in restart if k <= steps}
        | {float(times[-1])}
        | {b for b in ref.trajectory.breakpoints(float(times[-1])) if 0 < b < times[-1]}
    )

    run = Run.allocate(steps + 1, n)
    x = scenario.initial_states.ravel().copy()
    states = np.zeros((steps + 1, n * 3))
    adjacencies = np.zeros((steps + 1, n, n), dtype=bool)
    adjacency: BoolArray = fixed if fixed is not None else np.zeros((n, n), dtype=bool)
    previous: BoolArray | None = None
    for ta, tb in zip(stops, [*stops[1:], None], strict=True):
        k = int(round(ta / dt))
        if abs(k * dt - ta) < 1e-12 and k in restart:
            q = x.reshape(n, 3).copy()
            adjacency = at_tick_boundary(ta, q, perturb_at.get(k, []), graph, fixed, previous, run.events)
            x = q.ravel()
            states[k], adjacencies[k] = x, adjacency
        if tb is None:
            break
        samples, x, adjacency = integrate(rhs, (ta, tb), x, adjacency, ranged, times, run.events)
        previous = adjacency
        for tk, xk, adj in samples:
            kk = int(round(tk / dt))
            if abs(kk * dt - tk) < 1e-9:
                states[kk], adjacencies[kk] = xk, adj

    des = core.desired(times)
    for k in range(steps + 1):
        q = states[k].reshape(n, 3).copy()
        q[:, 2] = wrap_angle(q[:, 2])
        obs = core.observe(float(times[k]), q, des, k)
        run.record(k, obs, core.act(obs, core.all_visible(obs, adjacencies[k]), dt), adjacencies[k])
    return run
