"""What a node takes from the supervisor's reference: the scenario, its revision, period, mode,
and each robot's graph facts (who it may ever couple with, the range rule)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from swarm.core.gains import FormationGains
from swarm.scenario import RangeGraph, Scenario
from swarm.scenario.conditions import robot_stability_limit, stability_limit
from swarm.scenario.plants import chapter4_only


@dataclass
class FormationView:
    scenario: Scenario
    revision: int
    period_s: float
    mode: str
    gains: FormationGains = field(init=False)

    def __post_init__(self) -> None:
        self.gains = self.scenario.formation_gains()
        graph = self.scenario.graph
        self.range = graph if isinstance(graph, RangeGraph) else None
        self.cell_m = self.range.cell_m if self.range is not None else None
        self.max_degree = self.range.max_degree if self.range is not None else None
        self.limits = self.scenario.limits.actuator_limits()
        self.safety = self.scenario.safety  # the [safety] filter's parameters, or None
        self._potential: dict[int, frozenset[int]] = {}

    @property
    def size(self) -> int:
        return self.scenario.size

    def potential(self, agent: int) -> frozenset[int]:
        """Robots (ids) that robot `agent` may ever couple with (computed once per robot)."""
        got = self._potential.get(agent)
        if got is None:
            adj = self.gains.adjacency
            if adj is None:
                got = frozenset(range(1, self.size + 1)) - {agent}
            else:
                got = frozenset(int(j) + 1 for j in np.flatnonzero(adj[agent - 1]))
            self._potential[agent] = got
        return got

    def may_couple(self, i: int, j: int) -> bool:
        adj = self.gains.adjacency
        return i != j and (adj is None or bool(adj[i - 1, j - 1]))

    def stability_refusal(self, ids: list[int], allow: tuple[str, ...]) -> str | None:
        """Why these robots must not run at this period (their own Gershgorin bounds), or None."""
        allowed = {*allow, *self.scenario.allow_violations}
        if "sampled-stability" in allowed or "all" in allowed:
            return None
        if not chapter4_only(self.scenario):  # the per-robot rows are Chapter 4's: the formation's estimate
            lim = stability_limit(self.scenario)
            if self.period_s >= lim.dt_max_s:
                return (
                    f"agents {ids}: law {self.scenario.law.name} is unstable at a {self.period_s * 1e3:.3g} ms period: "
                    f"the formation's sampled-data estimate is {lim.dt_max_s * 1e3:.3g} ms. Use a shorter period "
                    f"(--dt) or gains that fit the rate; --allow sampled-stability runs it anyway"
                )
            return None
        for i in ids:
            lim, count = robot_stability_limit(self.scenario, self.gains, i - 1, self.max_degree)
            if self.period_s >= lim.dt_max_s:
                whole = stability_limit(self.scenario)
                return (
                    f"agent {i}: law {self.scenario.law.name} with these gains is unstable at a "
                    f"{self.period_s * 1e3:.3g} ms period: this robot's own bound (gains and {count} neighbours) "
                    f"is {lim.dt_max_s * 1e3:.3g} ms (the formation's is {whole.dt_max_s * 1e3:.3g} ms). Use a "
                    f"shorter period (--dt), gains that fit the rate, or the saturated law; --allow sampled-stability "
                    f"runs it anyway"
                )
        return None


def runtime_refusal(scenario: Scenario) -> str | None:
    """Why the distributed runtime cannot run this scenario (None: it can). Every law and plant
    runs (swarm/core/step.py says what each needs on the wire); the [safety] filter senses the
    robots within its radius, and with partitioned keys a robot hears only the cells around its
    own, so that radius must fit in one cell."""
    safety, graph = scenario.safety, scenario.graph
    cell_m = graph.cell_m if isinstance(graph, RangeGraph) else None
    if safety is not None and cell_m is not None and safety.sensing_radius_m > cell_m:
        return (
            f"scenario {scenario.name!r}: the [safety] filter's sensing radius {safety.sensing_radius_m:g} m exceeds "
            f"graph.cell_m = {cell_m:g} m: a robot hears only the cells around its own. Take cell_m >= "
            f"{safety.sensing_radius_m:g} m (or a smaller sensing_radius_m)"
        )
    return None
