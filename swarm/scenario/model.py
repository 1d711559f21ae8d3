"""Scenarios as files: the reference, robots, law, gains, graph and perturbations of one run.

A scenario is TOML validated by the models below. The thesis's scenarios ship in
``swarm/scenario/scenarios/``; any other file can be given by path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from swarm.core.gains import FormationGains
from swarm.core.geometry import FloatArray
from swarm.core.graph import BoolArray, chain_graph, complete_graph, edge_graph, empty_graph, ring_graph
from swarm.core.laws import LawConfig
from swarm.core.plant import EPUCK, ActuatorLimits, SimulatedUnicycles
from swarm.core.plants import SimulatedPlants
from swarm.core.reference import HeadingMode, Shape, Trajectory
from swarm.core.schedule import displacements_by_tick, steps_in
from swarm.core.step import FormationCore
from swarm.scenario.plants import initial_states, make_core, make_plants, robot_laws
from swarm.scenario.plants import validate as validate_plants
from swarm.scenario.probe import probe_plugins
from swarm.scenario.specs import LawSpec, PlantSpec, SafetySpec, UnicyclePlant, infer_plant_kinds

Vec2 = tuple[float, float]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Reference(_Model):
    """What the supervisor publishes as the virtual centre: trajectory, shape, heading mode."""

    trajectory: Trajectory
    shape: Shape
    heading: HeadingMode = "forward"


class Robot(_Model):
    """A robot: its id, initial state, and (optionally) its own plant (swarm.scenario.specs) and law.

    initial: (x [m], y [m], theta [rad]), then for a car-like phi [rad] (default 0), for a dynamic
    unicycle v [m/s] and omega [rad/s] (default 0, 0), for a plug-in plant the rest of its state.
    """

    id: int = Field(ge=1)
    initial: tuple[float, ...] = Field(min_length=3, max_length=32)
    plant: PlantSpec | None = None
    law: LawSpec | None = None


class Edge(_Model):
    """An undirected edge between two robot ids, optionally with its own pair gains.

    c_sigma is C_ij^sigma used by the first robot for the second; c_sigma_reverse (default:
    the same) is C_ji^sigma. Different values break the symmetry the theorems need.
    """

    between: tuple[int, int]
    c_sigma: Vec2 | None = None
    c_sigma_reverse: Vec2 | None = None
    c_theta: float | None = None


class FixedGraph(_Model):
    kind: Literal["none", "chain", "ring", "all-to-all"]


class EdgeListGraph(_Model):
    kind: Literal["edges"] = "edges"
    edges: list[Edge]


class RangeGraph(_Model):
    """Neighbours by range: an edge below radius_m, dropped above radius_m + hysteresis_m."""

    kind: Literal["range"] = "range"
    radius_m: float = Field(gt=0)
    hysteresis_m: float = Field(default=0.0, ge=0)
    #: Range-partitioned key space (runtime only): state keys carry a square cell of this side and
    #: each agent hears its own and the 8 adjacent cells. Must exceed radius + hysteresis; the
    #: excess is the margin robots close in while a new cell's subscription takes effect.
    cell_m: float | None = Field(default=None, gt=0)
    #: The most neighbours a robot can have at once (e.g. 8 on a lattice). The sampled-stability
    #: bound then takes each robot's max_degree largest pair gains (Gershgorin) instead of all
    #: N - 1 pairs; agents count the ticks on which they had more (AgentState.degree_exceeded).
    max_degree: int | None = Field(default=None, ge=1)

    @model_validator(mode="after")
    def _cell_covers_range(self) -> RangeGraph:
        reach = self.radius_m + self.hysteresis_m
        if self.cell_m is not None and self.cell_m <= reach:
            raise ValueError(
                f"cell_m = {self.cell_m:g} m must exceed radius_m + hysteresis_m = {reach:g} m, or a neighbour "
                f"could sit two cells away; take e.g. cell_m = {1.5 * reach:g}"
            )
        return self


GraphSpec = Annotated[FixedGraph | EdgeListGraph | RangeGraph, Field(discriminator="kind")]


class Gains(_Model):
    """Control gains. Each of c_e and c_theta is one value for all robots or one per robot.

    c_sigma and c_theta_pair are the pair gains of every edge that does not list its own.
    leader (robot id) is for the leader-follower law: only it keeps tracking gains.
    """

    c_e: Vec2 | list[Vec2] = (0.0, 0.0)
    c_theta: float | list[float] = 0.5
    c_sigma: Vec2 = (0.0, 0.0)
    c_theta_pair: float = 0.0
    leader: int | None = None
    #: Chapter 5: c_i^z of (5.35). Chapter 3 (3.28): c_i^vx, c_i^vv, c_i^omega. One value or one per robot.
    #: (Chapter 3 reads c_e as (c^x, c^y), c_sigma as (c~^x, c~^y), c_theta_pair as c~^theta; Chapter 5
    #: takes c_e = (c, c) and c_sigma = (c, c): one gain each.)
    c_z: float | list[float] | None = None
    c_vx: float | list[float] | None = None
    c_vv: float | list[float] | None = None
    c_omega: float | list[float] | None = None


class Perturbation(_Model):
    """Robot `agent` displaced by (dx_m, dy_m) at the first tick t_k >= t_s."""

    t_s: float = Field(ge=0)
    agent: int = Field(ge=1)
    dx_m: float
    dy_m: float


class Limits(_Model):
    """Actuator limits; preset "epuck" is 0.13 m/s and 1.7 rad/s."""

    preset: Literal["epuck"] | None = None
    v_max_m_s: float | None = Field(default=None, gt=0)
    omega_max_rad_s: float | None = Field(default=None, gt=0)

    def actuator_limits(self) -> ActuatorLimits:
        base = EPUCK if self.preset == "epuck" else ActuatorLimits()
        return ActuatorLimits(
            self.v_max_m_s if self.v_max_m_s is not None else base.v_max_m_s,
            self.omega_max_rad_s if self.omega_max_rad_s is not None else base.omega_max_rad_s,
        )


class Scenario(_Model):
    name: str
    description: str = ""
    formation: str = "default"
    law: LawSpec = LawConfig()
    reference: Reference
    robots: list[Robot] = Field(min_length=1)
    gains: Gains = Gains()
    graph: GraphSpec = FixedGraph(kind="none")
    perturbations: list[Perturbation] = []
    limits: Limits = Limits()
    plant: PlantSpec = UnicyclePlant()
    safety: SafetySpec | None = None
    duration_s: float = Field(gt=0)
    dt_s: float = Field(gt=0)
    settle_tolerance_m: float = Field(default=0.01, gt=0)
    allow_violations: list[str] = []

    @model_validator(mode="before")
    @classmethod
    def _plant_kinds(cls, data: Any) -> Any:
        """A [plant] (or a robot's plant) without `kind` is the plant its law drives."""
        return infer_plant_kinds(data)

    @field_validator("robots")
    @classmethod
    def _ids_one_to_n(cls, robots: list[Robot]) -> list[Robot]:
        ids = [r.id for r in robots]
        if ids != list(range(1, len(ids) + 1)):
            raise ValueError(f"robot ids must be 1..N in order, got {ids}")
        return robots

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        n = len(self.robots)
        if self.reference.shape.size != n:
            raise ValueError(f"the shape has {self.reference.shape.size} offsets but there are {n} robots")
        for name in ("c_e", "c_theta"):
            value = getattr(self.gains, name)
            if isinstance(value, list) and len(value) != n:
                raise ValueError(f"gains.{name} has {len(value)} entries for {n} robots")
        ids = set(range(1, n + 1))
        for p in self.perturbations:
            if p.agent not in ids:
                raise ValueError(f"perturbation at t = {p.t_s} names robot {p.agent}; robots are 1..{n}")
        partitioned = isinstance(self.graph, RangeGraph) and self.graph.cell_m is not None
        if partitioned and math.isinf(self.limits.actuator_limits().v_max_m_s):
            raise ValueError(
                "graph.cell_m (partitioned keys) needs a speed bound: set limits.v_max_m_s or a limits preset"
            )
        if isinstance(self.graph, EdgeListGraph):
            for edge in self.graph.edges:
                if not set(edge.between) <= ids:
                    raise ValueError(f"edge {edge.between} names a robot outside 1..{n}")
        if self.law.name == "leader-follower" and self.gains.leader not in ids:
            raise ValueError("law leader-follower needs gains.leader = the id of the leading robot")
        validate_plants(self)
        probe_plugins(self)
        return self

    @property
    def size(self) -> int:
        return len(self.robots)

    @property
    def initial_states(self) -> FloatArray:
        """(N, 3): the initial poses (x, y, theta)."""
        return np.array([r.initial[:3] for r in self.robots], dtype=float)

    @property
    def initial_full_states(self) -> FloatArray:
        """(N, W): the initial full states of the plants (swarm.core.plants), extras defaulting to 0."""
        return initial_states(self)

    @property
    def steps(self) -> int:
        """Ticks in the run: t_k = k dt for k = 0 .. steps."""
        return steps_in(self.duration_s, self.dt_s)

    def formation_gains(self) -> FormationGains:
        return build_gains(self)

    def core(self, indices: Sequence[int] | None = None) -> FormationCore:
        """The pure tick (swarm.core.step) of robots `indices` (0-based; default all N): FormationCore
        for Chapter 4 laws on unicycles, GeneralCore (same calls) for the other laws and mixed formations."""
        return make_core(self, indices)

    def plants(
        self, indices: Sequence[int] | None = None, states: Sequence[Sequence[float]] | None = None
    ) -> SimulatedUnicycles | SimulatedPlants:
        """Simulated plants of robots `indices` (default all N) from `states` (default the initial ones)."""
        return make_plants(self, indices, states)

    def displacements(self) -> dict[int, list[tuple[int, float, float]]]:
        """Scheduled perturbations as {tick: [(robot id, dx, dy)]} on this scenario's dt grid."""
        return displacements_by_tick(((p.t_s, p.agent, p.dx_m, p.dy_m) for p in self.perturbations), self.dt_s)

    def replace(self, **changes: object) -> Scenario:
        """A copy with fields changed, validated again."""
        data = self.model_dump()
        data.update({k: v.model_dump() if isinstance(v, BaseModel) else v for k, v in changes.items()})
        return Scenario.model_validate(data)


def build_gains(s: Scenario) -> FormationGains:
    n = s.size
    g = s.gains
    c_e = np.broadcast_to(np.asarray(g.c_e, dtype=float), (n, 2)).copy()
    for i, law in enumerate(robot_laws(s)):
        if not law.tracks:
            c_e[i] = 0.0
    if s.law.name == "leader-follower" and g.leader is not None:
        keep = c_e[g.leader - 1].copy()
        c_e[:] = 0.0
        c_e[g.leader - 1] = keep
    c_theta = np.broadcast_to(np.asarray(g.c_theta, dtype=float), (n,)).copy()
    pair_sigma = np.broadcast_to(np.asarray(g.c_sigma, dtype=float), (n, n, 2)).copy()
    pair_theta = np.full((n, n), float(g.c_theta_pair))
    graph = s.graph
    adjacency: BoolArray | None
    if isinstance(graph, RangeGraph):
        adjacency = None
    elif isinstance(graph, EdgeListGraph):
        pairs = [(e.between[0] - 1, e.between[1] - 1) for e in graph.edges]
        adjacency = edge_graph(n, pairs)
        for (i, j), e in zip(pairs, graph.edges, strict=True):
            fwd = e.c_sigma if e.c_sigma is not None else g.c_sigma
            rev = e.c_sigma_reverse if e.c_sigma_reverse is not None else fwd
            pair_sigma[i, j], pair_sigma[j, i] = fwd, rev
            if e.c_theta is not None:
                pair_theta[i, j] = pair_theta[j, i] = e.c_theta
    else:
        adjacency = {
            "none": empty_graph,
            "chain": chain_graph,
            "ring": ring_graph,
            "all-to-all": complete_graph,
        }[graph.kind](n)
    for k in range(n):
        pair_sigma[k, k] = 0.0
        pair_theta[k, k] = 0.0
    if adjacency is not None:
        pair_sigma *= adjacency[..., None]
        pair_theta *= adjacency
    return FormationGains(c_e, c_theta, pair_sigma, pair_theta, adjacency)
