"""Plant models: what a kind of robot is to the core, built-in or plug-in (docs/api.md, Plug-ins).

A plant model is an object made from its validated parameters (`Params`, a pydantic model) that
moves a batch of B robots of its kind: `step(state, u1, u2, dt)` over a held period (exact, or
rk4_step's fixed-step RK4) and `rate(state, u1, u2)` (the continuous simulator's right-hand
side), on states (B, W) laid out as its class's `state` names, (x, y, theta) first. Class
attributes: `kind` (its name), `state`, `inputs` (the names of u1, u2), `drives_like` (the plant
kinds whose laws may drive it besides its own, e.g. ("unicycle",) for a plant that takes
(v, omega)), `limited` (whether the scenario's [limits] clip (u1, u2) as (v, omega); False for
force inputs). Optional: `halt(state, dt)`, the inputs that stop it within dt (default zero).

The built-in ones: the kinematic unicycle (4.1), exact; the car-like (5.1), swarm.core.carlike,
with an error bound and a steering stop; the dynamic unicycle (3.21), swarm.core.dynamic_plant.
Their `advance` also returns the error bound and the stop hits (PlantStep).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, Protocol

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from swarm.core.carlike import DEFAULT_PHI_MAX_RAD, DEFAULT_TOL_M, carlike_rate, carlike_step
from swarm.core.dynamic_plant import RigidBodies, dynamic_unicycle_rate, dynamic_unicycle_step
from swarm.core.geometry import FloatArray
from swarm.core.plant import unicycle_rate, unicycle_step

BoolArray = NDArray[np.bool_]


class PlantModel(Protocol):
    """A plant model (module docstring)."""

    kind: ClassVar[str]
    state: ClassVar[tuple[str, ...]]

    def step(self, state: FloatArray, u1: FloatArray, u2: FloatArray, dt: float) -> FloatArray:
        """The states (B, W) after dt with (u1, u2) held."""
        ...

    def rate(self, state: FloatArray, u1: FloatArray, u2: FloatArray) -> FloatArray:
        """The state derivative (B, W)."""
        ...


@dataclass(frozen=True)
class PlantStep:
    """A batch after one held period: states (B, W), position error bounds (B,) m, steering stops met (B,)."""

    state: FloatArray
    error_bound_m: FloatArray
    stop_hit: BoolArray


def rk4_step(
    rate: Callable[[FloatArray, FloatArray, FloatArray], FloatArray],
    state: FloatArray,
    u1: FloatArray,
    u2: FloatArray,
    dt: float,
    substeps: int = 10,
) -> FloatArray:
    """`substeps` classical RK4 steps of x' = rate(x, u1, u2) over dt with (u1, u2) held (B, W).
    Each robot's row depends on its own row only, so a B = 1 agent and the simulator agree."""
    x = np.asarray(state, dtype=float)
    h = dt / substeps
    for _ in range(substeps):
        k1 = rate(x, u1, u2)
        k2 = rate(x + 0.5 * h * k1, u1, u2)
        k3 = rate(x + 0.5 * h * k2, u1, u2)
        k4 = rate(x + h * k3, u1, u2)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class UnicyclePlant(_Spec):
    """The kinematic unicycle (4.1) = (3.1): inputs (v, omega), state (x, y, theta)."""

    kind: Literal["unicycle"] = "unicycle"


class DynamicUnicyclePlant(_Spec):
    """The dynamic unicycle (3.21): inputs force F and torque tau, state (x, y, theta, v, omega)."""

    kind: Literal["dynamic-unicycle"] = "dynamic-unicycle"
    mass_kg: float = Field(gt=0)
    inertia_kg_m2: float = Field(gt=0)


class CarLikePlant(_Spec):
    """The car-like robot (5.1): inputs v and the steering rate omega, state (x, y, theta, phi)."""

    kind: Literal["carlike"] = "carlike"
    wheelbase_m: float = Field(gt=0)
    phi_max_rad: float = Field(default=DEFAULT_PHI_MAX_RAD, gt=0, lt=math.pi / 2)


def _none(b: int) -> tuple[FloatArray, BoolArray]:
    return np.zeros(b), np.zeros(b, dtype=bool)


class Unicycle:
    """(4.1), stepped exactly (swarm.core.plant.unicycle_step)."""

    kind: ClassVar[str] = "unicycle"
    state: ClassVar[tuple[str, ...]] = ("x", "y", "theta")
    inputs: ClassVar[tuple[str, str]] = ("v", "omega")
    drives_like: ClassVar[tuple[str, ...]] = ()
    limited: ClassVar[bool] = True
    Params: ClassVar[type[BaseModel]] = UnicyclePlant

    def __init__(self, params: UnicyclePlant | None = None) -> None:
        self.params = params if params is not None else UnicyclePlant()

    def step(self, state: FloatArray, u1: FloatArray, u2: FloatArray, dt: float) -> FloatArray:
        return unicycle_step(state, u1, u2, dt)

    def rate(self, state: FloatArray, u1: FloatArray, u2: FloatArray) -> FloatArray:
        return unicycle_rate(state, u1, u2)

    def advance(self, state: FloatArray, u1: FloatArray, u2: FloatArray, dt: float) -> PlantStep:
        return PlantStep(self.step(state, u1, u2, dt), *_none(state.shape[0]))


class CarLike:
    """(5.1), swarm.core.carlike.carlike_step per robot (its substeps chosen per robot)."""

    kind: ClassVar[str] = "carlike"
    state: ClassVar[tuple[str, ...]] = ("x", "y", "theta", "phi")
    inputs: ClassVar[tuple[str, str]] = ("v", "steering rate")
    drives_like: ClassVar[tuple[str, ...]] = ()
    limited: ClassVar[bool] = True
    Params: ClassVar[type[BaseModel]] = CarLikePlant

    def __init__(self, params: CarLikePlant) -> None:
        self.params = params

    def _ell(self, b: int) -> FloatArray:
        return np.full(b, self.params.wheelbase_m)

    def advance(self, state: FloatArray, u1: FloatArray, u2: FloatArray, dt: float) -> PlantStep:
        p = self.params
        s = carlike_step(state, u1, u2, dt, self._ell(state.shape[0]), p.phi_max_rad, DEFAULT_TOL_M, per_robot=True)
        return PlantStep(s.q, s.error_bound_m, s.stop_hit)

    def step(self, state: FloatArray, u1: FloatArray, u2: FloatArray, dt: float) -> FloatArray:
        return self.advance(state, u1, u2, dt).state

    def rate(self, state: FloatArray, u1: FloatArray, u2: FloatArray) -> FloatArray:
        return carlike_rate(state, u1, u2, self._ell(state.shape[0]))


class DynamicUnicycle:
    """(3.21), swarm.core.dynamic_plant.dynamic_unicycle_step per robot; inputs (F, tau), not limited."""

    kind: ClassVar[str] = "dynamic-unicycle"
    state: ClassVar[tuple[str, ...]] = ("x", "y", "theta", "v", "omega")
    inputs: ClassVar[tuple[str, str]] = ("force", "torque")
    drives_like: ClassVar[tuple[str, ...]] = ()
    limited: ClassVar[bool] = False
    Params: ClassVar[type[BaseModel]] = DynamicUnicyclePlant

    def __init__(self, params: DynamicUnicyclePlant) -> None:
        self.params = params

    def bodies(self, b: int) -> RigidBodies:
        return RigidBodies(np.full(b, self.params.mass_kg), np.full(b, self.params.inertia_kg_m2))

    def advance(self, state: FloatArray, u1: FloatArray, u2: FloatArray, dt: float) -> PlantStep:
        b = state.shape[0]
        nxt, bound = dynamic_unicycle_step(state, u1, u2, self.bodies(b), dt, per_robot=True)
        return PlantStep(nxt, bound, np.zeros(b, dtype=bool))

    def step(self, state: FloatArray, u1: FloatArray, u2: FloatArray, dt: float) -> FloatArray:
        return self.advance(state, u1, u2, dt).state

    def rate(self, state: FloatArray, u1: FloatArray, u2: FloatArray) -> FloatArray:
        return dynamic_unicycle_rate(state, u1, u2, self.bodies(state.shape[0]))

    def halt(self, state: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
        """The force and torque that bring (v, omega) to zero at the end of dt (a held F changes v by F dt / m)."""
        return -self.params.mass_kg * state[:, 3] / dt, -self.params.inertia_kg_m2 * state[:, 4] / dt


#: The built-in plant models, by kind.
BUILTIN_PLANTS: dict[str, type[Any]] = {"unicycle": Unicycle, "carlike": CarLike, "dynamic-unicycle": DynamicUnicycle}

__all__ = [
    "BUILTIN_PLANTS",
    "CarLike",
    "CarLikePlant",
    "DynamicUnicycle",
    "DynamicUnicyclePlant",
    "PlantModel",
    "PlantStep",
    "Unicycle",
    "UnicyclePlant",
    "rk4_step",
]
