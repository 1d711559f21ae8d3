"""The [plant] and [safety] sections of a scenario (Scenario.plant, Robot.plant, Scenario.safety):
their models, and the plant kind a section without `kind` takes from its law. swarm.scenario.plants
checks them against the laws and builds the cores and plants from them.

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
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from swarm.core.carlike import DEFAULT_PHI_MAX_RAD
from swarm.core.laws import LawConfig
from swarm.core.safety import SafetyConfig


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


__all__ = ["CarLikePlant", "DynamicUnicyclePlant", "PlantSpec", "SafetySpec", "UnicyclePlant", "infer_plant_kinds"]
