"""What a node takes from the supervisor's reference: the scenario, its revision, period, mode,
and each robot's graph facts (who it may ever couple with, the range rule)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from swarm.core.gains import FormationGains
from swarm.scenario import RangeGraph, Scenario
from swarm.scenario.conditions import robot_stability_limit, stability_limit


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
    """Why the distributed runtime cannot run this scenario yet (None: it can). It runs the laws
    that need one exchange of states per tick on kinematic unicycles: Chapter 4's and the
    kinematic and saturated Chapter 3 cascades (their receivers rotate e_j by the published
    theta_j); the dynamic cascade (error rates on the wire), car-likes (a second exchange per
    tick, swarm/core/step.py) and the [safety] filter (every robot heard) run in the simulators."""
    core = scenario.core([0])
    if core.state_width != 3 or getattr(core, "exchanges", 1) != 1:
        return (
            f"scenario {scenario.name!r}: law {scenario.law.name!r} on these plants does not run in the distributed "
            "runtime yet (it needs the dynamic plant's error rates or a second exchange per tick): use "
            "`swarm simulate` for it"
        )
    if getattr(scenario, "safety", None) is not None:
        return (
            f"scenario {scenario.name!r}: the [safety] filter runs in the simulators only so far: use `swarm simulate`"
        )
    return None
