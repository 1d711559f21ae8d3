"""A scenario's plants, per-robot laws and safety filter: the [plant] and [safety] sections, their
checks at the edge, and the cores and plant objects built from them.

    [plant]                      # every robot's, unless a robot gives its own
    kind = "carlike"             # "unicycle" (default) | "dynamic-unicycle" | "carlike"
    wheelbase_m = 0.1            # carlike: l; phi_max_rad (default pi/2 - 1e-3) the steering stop
                                 # dynamic-unicycle: mass_kg, inertia_kg_m2

    [[robots]]
    id = 3
    initial = [x, y, theta, phi]                       # carlike: phi optional (0); dynamic: v, omega (0, 0)
    plant = { kind = "carlike", wheelbase_m = 0.1 }    # this robot's plant
    law = { name = "carlike-backstepping", chi = { kind = "atan", bound = 0.05 } }   # this robot's law

    [safety]                     # the distributed CBF filter (swarm.core.safety), kinematic unicycles
    safety_distance_m = 0.08     # d_s; sensing_radius_m R_s; gamma; lookahead_m a; neighbour_speed_m_s v_o

A law drives one kind of plant (LawConfig.plant). A mixed formation combines one Chapter 4 law on
unicycles with one Chapter 5 law on car-likes: both couple the same world-frame errors e_j. The
Chapter 3 laws couple robot-frame errors and are formation-wide.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from swarm.core.carlike import DEFAULT_PHI_MAX_RAD
from swarm.core.general import ExtraGains, GeneralCore
from swarm.core.geometry import FloatArray
from swarm.core.laws import LawConfig
from swarm.core.plant import SimulatedUnicycles
from swarm.core.plants import PlantRows, SimulatedPlants
from swarm.core.safety import SafetyConfig
from swarm.core.step import FormationCore

if TYPE_CHECKING:
    from swarm.scenario.model import Scenario


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class UnicyclePlant(_Model):
    """The kinematic unicycle (4.1) = (3.1): inputs (v, omega), state (x, y, theta)."""

    kind: Literal["unicycle"] = "unicycle"


class DynamicUnicyclePlant(_Model):
    """The dynamic unicycle (3.21): inputs force F and torque tau, state (x, y, theta, v, omega)."""

    kind: Literal["dynamic-unicycle"] = "dynamic-unicycle"
    mass_kg: float = Field(gt=0)
    inertia_kg_m2: float = Field(gt=0)


class CarLikePlant(_Model):
    """The car-like robot (5.1): inputs v and the steering rate omega, state (x, y, theta, phi)."""

    kind: Literal["carlike"] = "carlike"
    wheelbase_m: float = Field(gt=0)
    phi_max_rad: float = Field(default=DEFAULT_PHI_MAX_RAD, gt=0, lt=math.pi / 2)


PlantSpec = Annotated[UnicyclePlant | DynamicUnicyclePlant | CarLikePlant, Field(discriminator="kind")]

#: What Robot.initial holds for each plant, after (x, y, theta).
_EXTRA_STATE = {"unicycle": (), "carlike": ("phi",), "dynamic-unicycle": ("v", "omega")}


class SafetySpec(_Model):
    """The safety filter's parameters (swarm.core.safety.SafetyConfig), SI units."""

    safety_distance_m: float = Field(ge=0)
    sensing_radius_m: float = Field(gt=0)
    gamma: float = Field(default=0.5, gt=0, le=1)
    lookahead_m: float = Field(default=0.05, gt=0)
    neighbour_speed_m_s: float | None = Field(default=None, ge=0)

    def config(self) -> SafetyConfig:
        return SafetyConfig(
            self.safety_distance_m,
            self.sensing_radius_m,
            self.gamma,
            self.lookahead_m,
            self.neighbour_speed_m_s,
        )


def robot_laws(s: Scenario) -> list[LawConfig]:
    return [r.law if r.law is not None else s.law for r in s.robots]


def robot_plants(s: Scenario) -> list[UnicyclePlant | DynamicUnicyclePlant | CarLikePlant]:
    return [r.plant if r.plant is not None else s.plant for r in s.robots]


def chapter4_only(s: Scenario) -> bool:
    """Chapter 4 laws on kinematic unicycles, no per-robot laws: FormationCore's own path."""
    return (
        all(r.law is None or r.law == s.law for r in s.robots)
        and s.law.chapter == 4
        and all(p.kind == "unicycle" for p in robot_plants(s))
    )


def exchanges(s: Scenario) -> int:
    """2 where car-likes need the neighbours' e_j' of the same instant (swarm.core.step), else 1."""
    return 2 if any(law.chapter == 5 for law in robot_laws(s)) else 1


def plant_rows(s: Scenario, indices: Sequence[int] | None = None) -> PlantRows:
    plants = robot_plants(s)
    idx = range(s.size) if indices is None else indices
    pick = [plants[i] for i in idx]

    def col(name: str, default: float = np.nan) -> FloatArray:
        return np.array([float(getattr(p, name, default)) for p in pick])

    kinds = tuple(p.kind for p in pick)
    return PlantRows(
        kinds, col("wheelbase_m"), col("phi_max_rad", DEFAULT_PHI_MAX_RAD), col("mass_kg"), col("inertia_kg_m2")
    )


def extra_gains(s: Scenario) -> ExtraGains:
    n, g = s.size, s.gains

    def per_robot(value: float | list[float] | None) -> FloatArray:
        return np.zeros(n) if value is None else np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()

    return ExtraGains(per_robot(g.c_z), per_robot(g.c_vx), per_robot(g.c_vv), per_robot(g.c_omega))


def initial_states(s: Scenario) -> FloatArray:
    """(N, W): every robot's initial full state (swarm.core.plants), the extras defaulting to 0."""
    return plant_rows(s).full_state([r.initial for r in s.robots])


def make_core(s: Scenario, indices: Sequence[int] | None = None) -> FormationCore:
    ref = s.reference
    idx = list(range(s.size) if indices is None else indices)
    safety = s.safety.config() if s.safety is not None else None
    limits = s.limits.actuator_limits()
    if chapter4_only(s):
        return FormationCore(s.law, ref.trajectory, ref.shape, ref.heading, s.formation_gains(), limits, idx, safety)
    laws = robot_laws(s)
    return GeneralCore(
        [laws[i] for i in idx],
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
    s: Scenario, indices: Sequence[int] | None = None, states: Sequence[Sequence[float]] | None = None
) -> SimulatedUnicycles | SimulatedPlants:
    """Simulated plants of robots `indices` (default all) from `states` (default their initial ones)."""
    idx = list(range(s.size) if indices is None else indices)
    start = [s.robots[i].initial for i in idx] if states is None else states
    limits = s.limits.actuator_limits()
    if all(p.kind == "unicycle" for p in robot_plants(s)):
        return SimulatedUnicycles([list(r)[:3] for r in start], limits)
    return SimulatedPlants(plant_rows(s, idx), start, limits)


def _law_plant(law: object) -> str | None:
    """The plant kind a law (a dict or a LawConfig) drives, if it can be told."""
    try:
        return (law if isinstance(law, LawConfig) else LawConfig.model_validate(law or {})).plant
    except (ValueError, TypeError):
        return None


def infer_plant_kinds(data: Any) -> Any:
    """Scenario data with `kind` filled into a [plant] (or a robot's plant) that lacks it: the plant
    its law (the robot's, else the scenario's) drives."""
    if not isinstance(data, dict):
        return data
    law = data.get("law", {})
    data = dict(data)
    plant = data.get("plant")
    if isinstance(plant, dict) and "kind" not in plant and (kind := _law_plant(law)):
        data["plant"] = {"kind": kind, **plant}
    robots = data.get("robots")
    if isinstance(robots, list):
        out = []
        for r in robots:
            if isinstance(r, dict) and isinstance(r.get("plant"), dict) and "kind" not in r["plant"]:
                kind = _law_plant(r.get("law", law))
                r = {**r, "plant": {"kind": kind, **r["plant"]}} if kind else r
            out.append(r)
        data["robots"] = out
    return data


def validate(s: Scenario) -> None:
    """The plant, law, gain and safety rules above, with readable errors (called by Scenario)."""
    laws, plants = robot_laws(s), robot_plants(s)
    for r, law, plant in zip(s.robots, laws, plants, strict=True):
        if law.plant != plant.kind:
            raise ValueError(
                f"robot {r.id} runs law {law.name!r}, which drives {law.plant!r} robots, but its plant is "
                f"{plant.kind!r}: give it (or [plant]) kind = {law.plant!r}"
                + {"carlike": " with wheelbase_m", "dynamic-unicycle": " with mass_kg and inertia_kg_m2"}.get(
                    law.plant, ""
                )
            )
        extra = _EXTRA_STATE[plant.kind]
        if len(r.initial) not in (3, 3 + len(extra)):
            want = ", ".join(("x", "y", "theta", *extra))
            raise ValueError(f"robot {r.id}: initial has {len(r.initial)} values; a {plant.kind} takes ({want})")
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
    if any(p.kind == "dynamic-unicycle" for p in plants) and s.limits != type(s.limits)():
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


def _validate_gains(s: Scenario, laws: list[LawConfig]) -> None:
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
    "PlantSpec",
    "SafetySpec",
    "UnicyclePlant",
    "chapter4_only",
    "exchanges",
    "extra_gains",
    "infer_plant_kinds",
    "initial_states",
    "make_core",
    "make_plants",
    "plant_rows",
    "robot_laws",
    "robot_plants",
    "validate",
]
