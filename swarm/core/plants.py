"""Batches of robots whose plants differ: unicycles (4.1), car-likes (5.1), dynamic unicycles
(3.21) and plug-in plants, each robot's model from swarm.core.registry (swarm.core.plant_models).

A batch's state is one array (B, W), each row a prefix of one layout shared by every plant: W is
the widest model's, and the columns beyond (x, y, theta) must mean the same in every model that
has them (each model's `state` names):

    W = 3   (x, y, theta)                 every robot a kinematic unicycle
    W = 4   (x, y, theta, phi)            car-likes among them (phi = 0 for the unicycles' rows)
    W = 5   (x, y, theta, v, omega)       dynamic unicycles (a formation of them only)

and each robot takes two inputs: (v, omega) for a kinematic unicycle, (v, steering rate) for a
car-like, (F, tau) for a dynamic unicycle, what its `inputs` say for a plug-in. `step` is the one
function that moves a batch over a held period; the core (swarm.core.step / swarm.core.general)
and the plant objects below both use it, so a simulated robot lands on the very same bits
whichever of them moves it. Each robot's step depends on its own row only (the car-like and
dynamic integrators choose their substeps per robot), so B = 1 agents and the B = N simulator
agree bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm.core.carlike import DEFAULT_PHI_MAX_RAD
from swarm.core.dynamic_plant import RigidBodies
from swarm.core.geometry import FloatArray
from swarm.core.plant import ActuatorLimits, unicycle_rate, unicycle_step
from swarm.core.plant_models import PlantStep, Unicycle

BoolArray = NDArray[np.bool_]

UNICYCLE, CARLIKE, DYNAMIC = "unicycle", "carlike", "dynamic-unicycle"
_NO_LIMITS = ActuatorLimits()


def _param(models: Sequence[Any], name: str, default: float) -> FloatArray:
    return np.array([float(getattr(getattr(m, "params", None), name, default)) for m in models])


@dataclass(frozen=True)
class PlantRows:
    """The plant model of each robot of a batch (B,), robots with equal models sharing one object;
    kind and the built-in plants' parameters per robot (NaN where a kind has none)."""

    models: tuple[Any, ...]
    groups: list[tuple[Any, NDArray[np.int64]]] = field(init=False, repr=False)
    layout: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        groups: dict[int, tuple[Any, list[int]]] = {}
        for b, m in enumerate(self.models):
            groups.setdefault(id(m), (m, []))[1].append(b)
        object.__setattr__(self, "groups", [(m, np.asarray(r, dtype=np.int64)) for m, r in groups.values()])
        layout: list[str] = []
        for m, _ in self.groups:
            names = list(type(m).state)
            for c, name in enumerate(names[: len(layout)]):
                if layout[c] != name:
                    raise ValueError(
                        f"plants {type(m).kind!r} and others in one batch disagree on state column {c} "
                        f"({name!r} against {layout[c]!r}): their states cannot share one layout"
                    )
            layout += names[len(layout) :]
        object.__setattr__(self, "layout", tuple(layout) or ("x", "y", "theta"))
        limited = {bool(getattr(m, "limited", True)) for m, _ in self.groups}
        if len(limited) > 1:
            raise ValueError(
                "plants driven by forces (dynamic unicycles) cannot share a batch with velocity-driven ones "
                "(their states and inputs differ)"
            )

    @staticmethod
    def unicycles(b: int) -> PlantRows:
        return PlantRows((Unicycle(),) * b)

    @property
    def size(self) -> int:
        return len(self.models)

    @property
    def kind(self) -> tuple[str, ...]:
        return tuple(type(m).kind for m in self.models)

    @property
    def carlike(self) -> BoolArray:
        return np.array([k == CARLIKE for k in self.kind], dtype=bool)

    @property
    def dynamic(self) -> BoolArray:
        return np.array([k == DYNAMIC for k in self.kind], dtype=bool)

    @property
    def forced(self) -> bool:
        """Inputs are forces (not clipped by the actuator limits; v, omega are states)."""
        return bool(self.groups) and not getattr(self.groups[0][0], "limited", True)

    @property
    def only_unicycles(self) -> bool:
        return all(type(m) is Unicycle for m, _ in self.groups)

    @property
    def wheelbase_m(self) -> FloatArray:
        return _param(self.models, "wheelbase_m", np.nan)

    @property
    def phi_max_rad(self) -> FloatArray:
        return _param(self.models, "phi_max_rad", DEFAULT_PHI_MAX_RAD)

    @property
    def mass_kg(self) -> FloatArray:
        return _param(self.models, "mass_kg", np.nan)

    @property
    def inertia_kg_m2(self) -> FloatArray:
        return _param(self.models, "inertia_kg_m2", np.nan)

    @property
    def width(self) -> int:
        """W of the batch's state layout (module docstring)."""
        return len(self.layout)

    def column(self, name: str) -> int | None:
        """The layout's column called `name`, if any."""
        return self.layout.index(name) if name in self.layout else None

    def bodies(self, rows: NDArray[np.int64]) -> RigidBodies:
        return RigidBodies(self.mass_kg[rows], self.inertia_kg_m2[rows])

    def full_state(self, poses: Sequence[Sequence[float]] | FloatArray) -> FloatArray:
        """Rows of (x, y, theta[, extras]) of any length up to W, padded with zeros to (B, W)."""
        rows = [list(map(float, r)) for r in poses]
        out = np.zeros((len(rows), self.width))
        for i, r in enumerate(rows):
            if len(r) > self.width:
                raise ValueError(f"robot row {i}: {len(r)} state values for a state of width {self.width}")
            out[i, : len(r)] = r
        return out


def step(rows: PlantRows, state: FloatArray, u1: FloatArray, u2: FloatArray, dt: float) -> PlantStep:
    """Every robot over dt with its inputs (u1, u2) held (already limited); state (B, W)."""
    b = state.shape[0]
    if rows.size == b and rows.only_unicycles and rows.width == 3:
        return PlantStep(unicycle_step(state, u1, u2, dt), np.zeros(b), np.zeros(b, bool))
    out = state.copy()
    bound = np.zeros(b)
    hit = np.zeros(b, dtype=bool)
    for model, r in rows.groups:
        w = len(type(model).state)
        advance = getattr(model, "advance", None)
        if advance is not None:
            s = advance(state[r, :w], u1[r], u2[r], dt)
            out[r, :w], bound[r], hit[r] = s.state, s.error_bound_m, s.stop_hit
        else:
            out[r, :w] = model.step(state[r, :w], u1[r], u2[r], dt)
    return PlantStep(out, bound, hit)


def rate(rows: PlantRows, state: FloatArray, u1: FloatArray, u2: FloatArray) -> FloatArray:
    """The batch's state derivative (B, W) under inputs (u1, u2): (4.1), (5.1), (3.21), a plug-in's."""
    if rows.width == 3 and rows.only_unicycles:
        return unicycle_rate(state, u1, u2)
    out = np.zeros_like(state)
    for model, r in rows.groups:
        w = len(type(model).state)
        out[r, :w] = model.rate(state[r, :w], u1[r], u2[r])
    return out


def halt_inputs(rows: PlantRows | None, state: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """Inputs that stop every robot within dt: zero for the kinematic plants; a model's own
    `halt` where it has one (dynamic unicycles: the force and torque that bring (v, omega) to zero
    at the end of the period)."""
    b = state.shape[0]
    u1, u2 = np.zeros(b), np.zeros(b)
    if rows is None:
        return u1, u2
    for model, r in rows.groups:
        halt = getattr(model, "halt", None)
        if halt is not None:
            u1[r], u2[r] = halt(state[r, : len(type(model).state)], dt)
    return u1, u2


def _ragged(states: Sequence[object]) -> bool:
    """Rows of different lengths (x, y, theta for one robot, x, y, theta, phi for another)."""
    return len({len(r) for r in states if isinstance(r, list | tuple)}) > 1


class SimulatedPlants:
    """B robots of any plants behind the Plant protocol (swarm.core.plant): pose, state, command, displace.

    command(u1, u2, dt) takes each robot's own inputs (see the module docstring); the actuator
    limits clip (v, omega) or (v, steering rate) of the velocity-driven plants (the dynamic
    unicycle's force and torque are not limited). `error_bound_m` accumulates each robot's
    integration error bound, `stop_hits` counts the periods in which a car-like met its steering stop.
    """

    def __init__(self, rows: PlantRows, states: ArrayLike, limits: ActuatorLimits = _NO_LIMITS) -> None:
        self.rows = rows
        if isinstance(states, list | tuple) and _ragged(states):  # a mixed batch's initial states
            self._s = rows.full_state([list(map(float, r)) for r in states])
        else:
            self._s = rows.full_state(np.atleast_2d(np.asarray(states, dtype=float)))
        car = rows.carlike
        if car.any() and np.any(np.abs(self._s[car, 3]) > rows.phi_max_rad[car]):
            raise ValueError(
                f"initial steering {self._s[car, 3]} beyond the stop (the model (5.1) is singular at pi/2)"
            )
        self.limits = limits
        self.error_bound_m = np.zeros(rows.size)
        self.stop_hits = np.zeros(rows.size, dtype=np.int64)

    @property
    def pose(self) -> FloatArray:
        return self._s[:, :3].copy()

    @property
    def state(self) -> FloatArray:
        """(B, W): the full states (module docstring), what FormationCore.observe takes."""
        return self._s.copy()

    def command(self, u1: ArrayLike, u2: ArrayLike, dt: float) -> None:
        a, b = np.asarray(u1, dtype=float), np.asarray(u2, dtype=float)
        if not self.rows.forced:
            a, b = self.limits.apply(a, b)
        s = step(self.rows, self._s, np.broadcast_to(a, (self.rows.size,)), np.broadcast_to(b, (self.rows.size,)), dt)
        self._s = s.state
        self.error_bound_m += s.error_bound_m
        self.stop_hits += s.stop_hit

    def displace(self, b: int, dx: float, dy: float) -> None:
        self._s[b, 0] += dx
        self._s[b, 1] += dy


__all__ = ["CARLIKE", "DYNAMIC", "UNICYCLE", "PlantRows", "PlantStep", "SimulatedPlants", "halt_inputs", "rate", "step"]
