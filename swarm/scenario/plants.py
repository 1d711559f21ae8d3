"""A scenario's plants, per-robot laws and safety filter: the checks of the [plant] and [safety]
sections (swarm.scenario.specs) against the laws, and the cores and plant objects built from them.

A law drives the plants it names (LawConfig.plant, a plug-in's `plants`; a plug-in plant may stand
in for others, its `drives_like`). A mixed formation combines one Chapter 4 law on unicycles with
one Chapter 5 law on car-likes: both couple the same world-frame errors e_j. The Chapter 3 laws
couple robot-frame errors and are formation-wide. Plug-in laws and plants are probed once on the
scenario's initial states (swarm.scenario.probe) when it is validated.

The functions read a scenario through ScenarioView (and its robots through RobotView): the parts
of swarm.scenario.model.Scenario they use, so that model.py can call them and this module needs
nothing of it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np
from pydantic import BaseModel

from swarm.core.gains import FormationGains
from swarm.core.general import ExtraGains, GeneralCore
from swarm.core.geometry import FloatArray
from swarm.core.laws import LawConfig
from swarm.core.laws.protocol import declared_reads
from swarm.core.plant import ActuatorLimits, SimulatedUnicycles
from swarm.core.plants import PlantRows, SimulatedPlants
from swarm.core.reference import HeadingMode, Shape, Trajectory
from swarm.core.registry import BoundLaw, bind_law, law_type
from swarm.core.step import FormationCore
from swarm.scenario.specs import (
    CarLikePlant,
    DynamicUnicyclePlant,
    PlantSpec,
    PluginLaw,
    PluginPlant,
    SafetySpec,
    UnicyclePlant,
    plant_class,
    plant_params,
)

LawSpec = LawConfig | PluginLaw


class RobotView(Protocol):
    """What the functions below read of a robot (swarm.scenario.model.Robot)."""

    @property
    def id(self) -> int: ...
    @property
    def initial(self) -> tuple[float, ...]: ...
    @property
    def plant(self) -> PlantSpec | None: ...
    @property
    def law(self) -> LawSpec | None: ...


class ReferenceView(Protocol):
    """The virtual centre (swarm.scenario.model.Reference)."""

    @property
    def trajectory(self) -> Trajectory: ...
    @property
    def shape(self) -> Shape: ...
    @property
    def heading(self) -> HeadingMode: ...


class GainsView(Protocol):
    """The per-robot gains of Chapters 5 and 3 (swarm.scenario.model.Gains): one value, one per robot, or unset."""

    @property
    def c_z(self) -> float | list[float] | None: ...
    @property
    def c_vx(self) -> float | list[float] | None: ...
    @property
    def c_vv(self) -> float | list[float] | None: ...
    @property
    def c_omega(self) -> float | list[float] | None: ...


class LimitsView(Protocol):
    """The [limits] section (swarm.scenario.model.Limits); its type's default instance bounds nothing."""

    def actuator_limits(self) -> ActuatorLimits: ...


class ScenarioView(Protocol):
    """What the functions below read of a scenario (swarm.scenario.model.Scenario)."""

    @property
    def robots(self) -> Sequence[RobotView]: ...
    @property
    def size(self) -> int: ...
    @property
    def law(self) -> LawSpec: ...
    @property
    def plant(self) -> PlantSpec: ...
    @property
    def gains(self) -> GainsView: ...
    @property
    def reference(self) -> ReferenceView: ...
    @property
    def limits(self) -> LimitsView: ...
    @property
    def safety(self) -> SafetySpec | None: ...
    @property
    def dt_s(self) -> float: ...
    def formation_gains(self) -> FormationGains: ...


def robot_laws(s: ScenarioView) -> list[LawSpec]:
    return [r.law if r.law is not None else s.law for r in s.robots]


def robot_plants(s: ScenarioView) -> list[PlantSpec]:
    return [r.plant if r.plant is not None else s.plant for r in s.robots]


def has_plugins(s: ScenarioView) -> bool:
    """Whether a robot runs a plug-in law or is a plug-in plant."""
    return any(isinstance(x, PluginLaw) for x in robot_laws(s)) or any(
        isinstance(p, PluginPlant) for p in robot_plants(s)
    )


def chapter4_only(s: ScenarioView) -> bool:
    """Chapter 4 laws on kinematic unicycles, no per-robot laws: FormationCore's own path."""
    return (
        all(r.law is None or r.law == s.law for r in s.robots)
        and s.law.chapter == 4
        and all(p.kind == "unicycle" for p in robot_plants(s))
    )


def law_reads(law: LawSpec) -> tuple[str, ...]:
    """The neighbour fields a law reads (swarm.core.laws.protocol)."""
    return declared_reads(law_type(law.name))


def exchanges(s: ScenarioView) -> int:
    """2 where a law needs the neighbours' e_j' of the same instant (the car-likes'; swarm.core.step), else 1."""
    return 2 if any("e_rate" in law_reads(law) for law in set(robot_laws(s))) else 1


def plant_rows(s: ScenarioView, indices: Sequence[int] | None = None) -> PlantRows:
    """The plant models of robots `indices` (default all), robots with equal [plant] sections sharing one."""
    plants = robot_plants(s)
    idx = range(s.size) if indices is None else indices
    made: dict[BaseModel, object] = {}
    models = []
    for i in idx:
        spec = plants[i]
        if spec not in made:
            cls, params = plant_class(spec), plant_params(spec)
            made[spec] = cls(params) if params is not None else cls()
        models.append(made[spec])
    return PlantRows(tuple(models))


def bound_laws(s: ScenarioView, indices: Sequence[int]) -> list[BoundLaw]:
    """Each robot's law object (robots with equal laws sharing one)."""
    laws = robot_laws(s)
    made: dict[LawSpec, BoundLaw] = {}
    out = []
    for i in indices:
        law = laws[i]
        if law not in made:
            made[law] = law.bound() if isinstance(law, PluginLaw) else bind_law(law)
        out.append(made[law])
    return out


def extra_gains(s: ScenarioView) -> ExtraGains:
    n, g = s.size, s.gains

    def per_robot(value: float | list[float] | None) -> FloatArray:
        return np.zeros(n) if value is None else np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()

    return ExtraGains(per_robot(g.c_z), per_robot(g.c_vx), per_robot(g.c_vv), per_robot(g.c_omega))


def initial_states(s: ScenarioView) -> FloatArray:
    """(N, W): every robot's initial full state (swarm.core.plants), the extras defaulting to 0."""
    return plant_rows(s).full_state([r.initial for r in s.robots])


def make_core(s: ScenarioView, indices: Sequence[int] | None = None) -> FormationCore:
    ref = s.reference
    idx = list(range(s.size) if indices is None else indices)
    safety = s.safety.config() if s.safety is not None else None
    limits = s.limits.actuator_limits()
    if chapter4_only(s):
        assert isinstance(s.law, LawConfig)  # a Chapter 4 law
        return FormationCore(s.law, ref.trajectory, ref.shape, ref.heading, s.formation_gains(), limits, idx, safety)
    return GeneralCore(
        bound_laws(s, idx),
        plant_rows(s, idx),
        ref.trajectory,
        ref.shape,
        ref.heading,
        s.formation_gains(),
        extra_gains(s),
        limits,
        idx,
        exchanges(s),
        safety,
    )


def make_plants(
    s: ScenarioView, indices: Sequence[int] | None = None, states: Sequence[Sequence[float]] | None = None
) -> SimulatedUnicycles | SimulatedPlants:
    """Simulated plants of robots `indices` (default all) from `states` (default their initial ones)."""
    idx = list(range(s.size) if indices is None else indices)
    start = [s.robots[i].initial for i in idx] if states is None else states
    limits = s.limits.actuator_limits()
    if all(isinstance(p, UnicyclePlant) for p in robot_plants(s)):
        return SimulatedUnicycles([list(r)[:3] for r in start], limits)
    return SimulatedPlants(plant_rows(s, idx), start, limits)


def validate(s: ScenarioView) -> None:
    """The plant, law, gain and safety rules above, with readable errors (called by Scenario)."""
    laws, plants = robot_laws(s), robot_plants(s)
    for r, law, plant in zip(s.robots, laws, plants, strict=True):
        cls = plant_class(plant)
        if not {plant.kind, cls.kind, *getattr(cls, "drives_like", ())} & set(law.plants):
            raise ValueError(
                f"robot {r.id} runs law {law.name!r}, which drives {' or '.join(map(repr, law.plants))} robots, "
                f"but its plant is {plant.kind!r}: give it (or [plant]) kind = {law.plant!r}"
                + {"carlike": " with wheelbase_m", "dynamic-unicycle": " with mass_kg and inertia_kg_m2"}.get(
                    law.plant, ""
                )
            )
        state = tuple(cls.state)
        if len(r.initial) not in (3, len(state)):
            want = ", ".join(state)
            raise ValueError(f"robot {r.id}: initial has {len(r.initial)} values; a {plant.kind} takes ({want})")
    plant_rows(s)  # one state layout for the whole formation (raises if the plants' layouts disagree)
    chapters = {law.chapter for law in laws}
    if 3 in chapters and len(set(laws)) > 1:
        raise ValueError(
            "the Chapter 3 laws couple robot-frame errors and need their neighbours to run the same law: "
            f"every robot must run {laws[0].name!r} (robots run {sorted({law.name for law in laws})})"
        )
    for chapter in (4, 5):
        kinds = {law for law in laws if law.chapter == chapter}
        if len(kinds) > 1:
            raise ValueError(
                f"a formation runs at most one Chapter {chapter} law (one set of saturation functions); "
                f"got {sorted(k.name for k in kinds)}"
            )
    if 5 in chapters and s.reference.heading != "forward":
        raise ValueError(
            'the car-like laws drive forwards (Theorem 5.2.1 needs v_i^d > 0): reference.heading = "forward"'
        )
    _validate_gains(s, laws)
    if any(not getattr(plant_class(p), "limited", True) for p in plants) and s.limits != type(s.limits)():
        raise ValueError(
            "[limits] bound (v, omega), the inputs of kinematic plants; the dynamic unicycle takes force and torque "
            "(its v, omega are states): remove [limits]"
        )
    if s.safety is not None:
        if any(p.kind != "unicycle" for p in plants):
            raise ValueError("[safety] filters (v, omega) of kinematic unicycles; this formation has other plants")
        lim = s.limits.actuator_limits()
        if not (math.isfinite(lim.v_max_m_s) and math.isfinite(lim.omega_max_rad_s)):
            raise ValueError('[safety] needs finite actuator limits: set [limits] (e.g. preset = "epuck")')


def _validate_gains(s: ScenarioView, laws: list[LawSpec]) -> None:
    g = s.gains
    names = {law.name for law in laws}
    needs = {
        "c_z": any(law.chapter == 5 for law in laws),
        "c_vx": "cascade-dynamic" in names,
        "c_vv": "cascade-dynamic" in names,
        "c_omega": "cascade-dynamic" in names,
    }
    for name, needed in needs.items():
        value = getattr(g, name)
        user = "the car-like laws" if name == "c_z" else "law 'cascade-dynamic'"
        if needed and value is None:
            raise ValueError(f"{user} need{'s' if name != 'c_z' else ''} gains.{name} (one value, or one per robot)")
        if not needed and value is not None:
            raise ValueError(f"gains.{name} is used only by {user}, which no robot runs: remove it")
        if isinstance(value, list) and len(value) != s.size:
            raise ValueError(f"gains.{name} has {len(value)} entries for {s.size} robots")
    car = [i for i, law in enumerate(laws) if law.chapter == 5]
    if not car:
        return
    fg = s.formation_gains()
    for i in car:
        if fg.c_e[i, 0] != fg.c_e[i, 1]:
            raise ValueError(
                f"robot {i + 1} (car-like law) takes one tracking gain c_i^e: give c_e = [c, c] "
                f"(got {fg.c_e[i].tolist()})"
            )
        bad = np.flatnonzero(
            (fg.pair_sigma[i, :, 0] != fg.pair_sigma[i, :, 1]) | (fg.pair_sigma[:, i, 0] != fg.pair_sigma[:, i, 1])
        )
        if bad.size:
            j = int(bad[0])
            raise ValueError(
                f"robot {i + 1} (car-like law) takes one coupling gain c_ij per edge: give c_sigma = [c, c] on its "
                f"edges (edge {i + 1}-{j + 1} has {fg.pair_sigma[i, j].tolist()} / {fg.pair_sigma[j, i].tolist()})"
            )


__all__ = [
    "CarLikePlant",
    "DynamicUnicyclePlant",
    "GainsView",
    "LimitsView",
    "PlantSpec",
    "ReferenceView",
    "RobotView",
    "SafetySpec",
    "ScenarioView",
    "UnicyclePlant",
    "bound_laws",
    "chapter4_only",
    "exchanges",
    "extra_gains",
    "has_plugins",
    "initial_states",
    "law_reads",
    "make_core",
    "make_plants",
    "plant_rows",
    "robot_laws",
    "robot_plants",
    "validate",
]
