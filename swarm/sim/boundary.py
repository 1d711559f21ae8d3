"""What happens at t_k in the simulator: due perturbations, the graph in force, then the exchanges and u_k."""

from __future__ import annotations

from swarm.core.geometry import FloatArray
from swarm.core.graph import BoolArray, edge_events, range_graph
from swarm.core.step import Commands, FormationCore, Neighbours, Observation
from swarm.scenario import GraphSpec, RangeGraph


def at_tick_boundary(
    t: float,
    q: FloatArray,
    displacements: list[tuple[int, float, float]],
    graph: GraphSpec,
    fixed: BoolArray | None,
    previous: BoolArray | None,
    events: list[dict[str, object]],
) -> BoolArray:
    """Due perturbations (robot id, dx, dy) move robots (q in place), then the graph updates.

    Returns the adjacency in force from t_k; perturbation and edge events are appended to `events`.
    """
    for agent, dx, dy in displacements:
        q[agent - 1, 0] += dx
        q[agent - 1, 1] += dy
        events.append({"t": t, "kind": "perturbation", "agents": [agent], "dx_m": dx, "dy_m": dy})
    if isinstance(graph, RangeGraph):
        adjacency = range_graph(q[:, :2], graph.radius_m, graph.hysteresis_m, previous)
    else:
        assert fixed is not None
        adjacency = fixed
    if previous is None or (previous != adjacency).any():
        events.extend(edge_events(t, previous, adjacency))
    return adjacency


def neighbours_at(core: FormationCore, obs: Observation, adjacency: BoolArray) -> Neighbours:
    """Every state visible (B = N), with both exchanges of a two-exchange core done at this same
    instant (swarm.core.step): the speeds first, then the slots get every robot's e_j'."""
    nbrs = core.all_visible(obs, adjacency)
    if core.exchanges == 2:
        nbrs = nbrs.with_e_rate_of(core.act_speed(obs, nbrs).e_rate)
    return nbrs


def act_all(core: FormationCore, obs: Observation, adjacency: BoolArray, dt: float) -> Commands:
    """The tick's commands of all N robots (the safety filter, if any, sees every other robot)."""
    nbrs = neighbours_at(core, obs, adjacency)
    if core.safety is None:
        return core.act(obs, nbrs, dt)
    return core.act(obs, nbrs, dt, core.everyone(obs))
