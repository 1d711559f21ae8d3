"""Centralised simulator, continuous mode: a high-accuracy reference solution.

The closed loop (4.1) with the law evaluated continuously is integrated by DOP853 (rtol 1e-12,
atol 1e-13), restarted at every perturbation and every breakpoint of the reference (where
omega_vc^d may jump), and sampled on the output grid t_k = k dt. A range graph is re-evaluated
at each output point and held in between (the only sampled element of this mode).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from swarm.geometry import FloatArray, wrap_angle
from swarm.graph import BoolArray, range_graph
from swarm.plant import unicycle_rate
from swarm.reference import desired_states
from swarm.scenario import RangeGraph, Scenario
from swarm.sim.discrete import graph_events
from swarm.sim.run import Run
from swarm.sim.tick import formation_tick, tick_of

RTOL = 1e-12
ATOL = 1e-13


def simulate_continuous(scenario: Scenario) -> Run:
    n, dt, steps = scenario.size, scenario.dt_s, scenario.steps
    gains = scenario.formation_gains()
    limits = scenario.limits.actuator_limits()
    ref = scenario.reference
    law = scenario.law
    times = np.arange(steps + 1) * dt
    graph = scenario.graph

    def rhs(t: float, x: FloatArray, adjacency: BoolArray) -> FloatArray:
        q = x.reshape(n, 3)
        d = desired_states(ref.trajectory, ref.shape, np.array([t]), ref.heading)
        r = formation_tick(law, gains, adjacency, limits, q, d.p[0], d.theta[0], d.v[0], d.omega[0])
        return unicycle_rate(q, r.v_applied, r.omega_applied).ravel()

    # The integration restarts at perturbation ticks (and at every tick for a range graph,
    # whose edges are held between ticks) and at the reference's breakpoints.
    perturb_at: dict[int, list[tuple[int, float, float]]] = {}
    for p in scenario.perturbations:
        perturb_at.setdefault(tick_of(p.t_s, dt), []).append((p.agent - 1, p.dx_m, p.dy_m))
    restart = set(range(steps + 1)) if isinstance(graph, RangeGraph) else {0, *perturb_at}
    stops = sorted(
        {float(times[k]) for k in restart if k <= steps}
        | {float(times[-1])}
        | {b for b in ref.trajectory.breakpoints(float(times[-1])) if 0 < b < times[-1]}
    )

    run = Run.allocate(steps + 1, n)
    x = scenario.initial_states.ravel().copy()
    states = np.zeros((steps + 1, n * 3))
    adjacencies = np.zeros((steps + 1, n, n), dtype=bool)
    adjacency = gains.adjacency
    previous: BoolArray | None = None
    for ta, tb in zip(stops, [*stops[1:], None], strict=True):
        k = int(round(ta / dt))
        if abs(k * dt - ta) < 1e-12 and k in restart:
            q = x.reshape(n, 3).copy()
            for idx, dx, dy in perturb_at.get(k, []):
                q[idx, 0] += dx
                q[idx, 1] += dy
                run.events.append({"t": ta, "kind": "perturbation", "agents": [idx + 1], "dx_m": dx, "dy_m": dy})
            x = q.ravel()
            if isinstance(graph, RangeGraph):
                adjacency = range_graph(q[:, :2], graph.radius_m, graph.hysteresis_m, previous)
            assert adjacency is not None
            if previous is None or not np.array_equal(previous, adjacency):
                run.events.extend(graph_events(ta, previous, adjacency))
            previous = adjacency
            states[k] = x
            adjacencies[k:] = adjacency
        if tb is None:
            break
        grid = times[(times > ta + 1e-12) & (times < tb - 1e-12)]
        sol = solve_ivp(rhs, (ta, tb), x, method="DOP853", t_eval=[*grid, tb], rtol=RTOL, atol=ATOL, args=(adjacency,))
        if not sol.success:
            raise RuntimeError(f"continuous integration failed on [{ta}, {tb}]: {sol.message}")
        for tk, xk in zip(sol.t, sol.y.T, strict=True):
            kk = int(round(tk / dt))
            if abs(kk * dt - tk) < 1e-9:
                states[kk] = xk
        x = sol.y[:, -1].copy()

    des = desired_states(ref.trajectory, ref.shape, times, ref.heading)
    for k in range(steps + 1):
        q = states[k].reshape(n, 3).copy()
        q[:, 2] = wrap_angle(q[:, 2])
        r = formation_tick(law, gains, adjacencies[k], limits, q, des.p[k], des.theta[k], des.v[k], des.omega[k])
        run.t[k] = times[k]
        run.q[k] = q
        run.p_d[k], run.theta_d[k] = des.p[k], des.theta[k]
        run.e[k], run.theta_e[k] = r.e, r.theta_e
        run.v[k], run.omega[k] = r.v, r.omega
        run.v_applied[k], run.omega_applied[k] = r.v_applied, r.omega_applied
        run.adjacency[k] = adjacencies[k]
    return run
