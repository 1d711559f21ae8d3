"""Centralised simulator, continuous mode: a high-accuracy reference solution.

The closed loop (the plants (4.1), (5.1) or (3.21) with their laws' continuous forms: a car-like's
steering law sees its neighbours' error rates of the same instant) is integrated by DOP853 (rtol 1e-12,
atol 1e-13), restarted at every perturbation and every breakpoint of the reference (where
omega_vc^d may jump), and sampled on the output grid t_k = k dt. A range graph switches where a
pair distance crosses its threshold, located as an integration event (swarm.sim.events), so the
result does not depend on dt; the inputs recorded at t_k use the graph in force at t_k. The
safety filter is refused: it is a discrete-time barrier condition with no continuous variant. A
law that fails (a plug-in that raises or returns non-finite inputs) halts its robot from the first
instant it failed at; a "law_failed" event records it.
"""

from __future__ import annotations

import numpy as np

from swarm.core.geometry import FloatArray, wrap_angle
from swarm.core.graph import BoolArray
from swarm.core.run import Run
from swarm.exceptions import ScenarioError
from swarm.scenario import RangeGraph, Scenario
from swarm.sim.boundary import act_all, at_tick_boundary, neighbours_at
from swarm.sim.discrete import law_failed_events
from swarm.sim.events import ATOL, RTOL, integrate

__all__ = ["ATOL", "RTOL", "simulate_continuous"]


def simulate_continuous(scenario: Scenario) -> Run:
    if scenario.safety is not None:
        raise ScenarioError(
            f"scenario {scenario.name!r} runs the safety filter, a discrete-time barrier condition on inputs held "
            "over dt (swarm.core.safety) that has no continuous variant: simulate it in discrete mode"
        )
    n, dt, steps = scenario.size, scenario.dt_s, scenario.steps
    core = scenario.core()
    w = core.state_width
    fixed = scenario.formation_gains().adjacency
    ref = scenario.reference
    times = np.arange(steps + 1) * dt
    graph = scenario.graph
    ranged = graph if isinstance(graph, RangeGraph) else None

    def rhs(t: float, x: FloatArray, adjacency: BoolArray) -> FloatArray:
        q = x.reshape(n, w)
        obs = core.observe(t, q)
        return core.state_rate(obs, neighbours_at(core, obs, adjacency)).ravel()

    # The integration restarts at perturbation ticks and at the reference's breakpoints.
    perturb_at = scenario.displacements()
    restart = {0, *perturb_at}
    stops = sorted(
        {float(times[k]) for k in restart if k <= steps}
        | {float(times[-1])}
        | {b for b in ref.trajectory.breakpoints(float(times[-1])) if 0 < b < times[-1]}
    )

    run = Run.allocate(steps + 1, n, w)
    x = scenario.initial_full_states.ravel().copy()
    states = np.zeros((steps + 1, n * w))
    adjacencies = np.zeros((steps + 1, n, n), dtype=bool)
    adjacency: BoolArray = fixed if fixed is not None else np.zeros((n, n), dtype=bool)
    previous: BoolArray | None = None
    for ta, tb in zip(stops, [*stops[1:], None], strict=True):
        k = int(round(ta / dt))
        if abs(k * dt - ta) < 1e-12 and k in restart:
            q = x.reshape(n, w).copy()
            adjacency = at_tick_boundary(ta, q, perturb_at.get(k, []), graph, fixed, previous, run.events)
            x = q.ravel()
            states[k], adjacencies[k] = x, adjacency
        if tb is None:
            break
        samples, x, adjacency = integrate(rhs, (ta, tb), x, adjacency, ranged, times, run.events, w)
        previous = adjacency
        for tk, xk, adj in samples:
            kk = int(round(tk / dt))
            if abs(kk * dt - tk) < 1e-9:
                states[kk], adjacencies[kk] = xk, adj

    des = core.desired(times)
    for k in range(steps + 1):
        q = states[k].reshape(n, w).copy()
        q[:, 2] = wrap_angle(q[:, 2])
        obs = core.observe(float(times[k]), q, des, k)
        run.record(k, obs, act_all(core, obs, adjacencies[k], dt), adjacencies[k])
    failed = {int(ev["agents"][0]): ev for ev in reversed(law_failed_events(core))}  # type: ignore[index]
    if failed:  # each robot's first failure, in time order with the other events
        run.events.extend(failed.values())
        run.events.sort(key=lambda ev: float(ev["t"]))  # type: ignore[arg-type]
    run.finish()
    return run
