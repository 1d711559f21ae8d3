"""Batches of robots whose plants differ: kinematic unicycles (4.1), car-likes (5.1), dynamic unicycles (3.21).

A batch's state is one array (B, W), each row a prefix-padded layout shared by every plant:

    W = 3   (x, y, theta)                 every robot a kinematic unicycle
    W = 4   (x, y, theta, phi)            car-likes among them (phi = 0 for the unicycles' rows)
    W = 5   (x, y, theta, v, omega)       dynamic unicycles (a formation of them only)

and each robot takes two inputs: (v, omega) for a kinematic unicycle, (v, steering rate) for a
car-like, (F, tau) for a dynamic unicycle. `step` is the one function that moves a batch over a
held period; the core (swarm.core.step / swarm.core.general) and the plant objects below both
use it, so a simulated robot lands on the very same bits whichever of them moves it. Each
robot's step depends on its own row only (the car-like and dynamic integrators choose their
substeps per robot), so B = 1 agents and the B = N simulator agree bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm.core.carlike import DEFAULT_PHI_MAX_RAD, DEFAULT_TOL_M, carlike_rate, carlike_step
from swarm.core.dynamic_plant import RigidBodies, dynamic_unicycle_rate, dynamic_unicycle_step
from swarm.core.geometry import FloatArray
from swarm.core.plant import ActuatorLimits, unicycle_rate, unicycle_step

BoolArray = NDArray[np.bool_]

UNICYCLE, CARLIKE, DYNAMIC = "unicycle", "carlike", "dynamic-unicycle"
_NO_LIMITS = ActuatorLimits()


@dataclass(frozen=True)
class PlantRows:
    """The plant of each robot of a batch: kind and parameters, (B,) each (NaN where a kind has none)."""

    kind: tuple[str, ...]
    wheelbase_m: FloatArray = field(default_factory=lambda: np.zeros(0))
    phi_max_rad: FloatArray = field(default_factory=lambda: np.zeros(0))
    mass_kg: FloatArray = field(default_factory=lambda: np.zeros(0))
    inertia_kg_m2: FloatArray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        b = len(self.kind)
        for name, default in (
            ("wheelbase_m", np.nan),
            ("phi_max_rad", DEFAULT_PHI_MAX_RAD),
            ("mass_kg", np.nan),
            ("inertia_kg_m2", np.nan),
        ):
            a = np.asarray(getattr(self, name), dtype=float)
            object.__setattr__(self, name, np.full(b, default) if a.size == 0 else np.broadcast_to(a, (b,)).copy())
        if self.dynamic.any() and not self.dynamic.all():
            raise ValueError("dynamic unicycles cannot share a batch with kinematic plants (their states differ)")

    @staticmethod
    def unicycles(b: int) -> PlantRows:
        return PlantRows((UNICYCLE,) * b)

    @property
    def size(self) -> int:
        return len(self.kind)

    @property
    def carlike(self) -> BoolArray:
        return np.array([k == CARLIKE for k in self.kind], dtype=bool)

    @property
    def dynamic(self) -> BoolArray:
        return np.array([k == DYNAMIC for k in self.kind], dtype=bool)

    @property
    def width(self) -> int:
        """W of the batch's state layout (module docstring)."""
        if self.dynamic.any():
            return 5
        return 4 if self.carlike.any() else 3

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


def _groups(rows: PlantRows) -> list[tuple[str, NDArray[np.int64], float]]:
    """(kind, row indices, phi_max) for each kind present (car-likes split by their steering stop)."""
    out: list[tuple[str, NDArray[np.int64], float]] = []
    car, dyn = rows.carlike, rows.dynamic
    uni = ~car & ~dyn
    if uni.any():
        out.append((UNICYCLE, np.flatnonzero(uni), 0.0))
    for stop in np.unique(rows.phi_max_rad[car]):
        out.append((CARLIKE, np.flatnonzero(car & (rows.phi_max_rad == stop)), float(stop)))
    if dyn.any():
        out.append((DYNAMIC, np.flatnonzero(dyn), 0.0))
    return out


@dataclass(frozen=True)
class PlantStep:
    """A batch after one held period: states (B, W), position error bounds (B,) m, steering stops met (B,)."""

    state: FloatArray
    error_bound_m: FloatArray
    stop_hit: BoolArray


def step(rows: PlantRows, state: FloatArray, u1: FloatArray, u2: FloatArray, dt: float) -> PlantStep:
    """Every robot over dt with its inputs (u1, u2) held (already limited); state (B, W)."""
    if len(rows.kind) == state.shape[0] and rows.width == 3:
        return PlantStep(unicycle_step(state, u1, u2, dt), np.zeros(state.shape[0]), np.zeros(state.shape[0], bool))
    out = state.copy()
    bound = np.zeros(state.shape[0])
    hit = np.zeros(state.shape[0], dtype=bool)
    for kind, r, stop in _groups(rows):
        if kind == UNICYCLE:
            out[r, :3] = unicycle_step(state[r, :3], u1[r], u2[r], dt)
        elif kind == CARLIKE:
            s = carlike_step(state[r, :4], u1[r], u2[r], dt, rows.wheelbase_m[r], stop, DEFAULT_TOL_M, per_robot=True)
            out[r, :4], bound[r], hit[r] = s.q, s.error_bound_m, s.stop_hit
        else:
            out[r], bound[r] = dynamic_unicycle_step(state[r], u1[r], u2[r], rows.bodies(r), dt, per_robot=True)
    return PlantStep(out, bound, hit)


def rate(rows: PlantRows, state: FloatArray, u1: FloatArray, u2: FloatArray) -> FloatArray:
    """The batch's state derivative (B, W) under inputs (u1, u2): (4.1), (5.1), (3.21)."""
    if rows.width == 3:
        return unicycle_rate(state, u1, u2)
    out = np.zeros_like(state)
    for kind, r, _ in _groups(rows):
        if kind == UNICYCLE:
            out[r, :3] = unicycle_rate(state[r, :3], u1[r], u2[r])
        elif kind == CARLIKE:
            out[r, :4] = carlike_rate(state[r, :4], u1[r], u2[r], rows.wheelbase_m[r])
        else:
            out[r] = dynamic_unicycle_rate(state[r], u1[r], u2[r], rows.bodies(r))
    return out


def halt_inputs(rows: PlantRows | None, state: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """Inputs that stop every robot within dt: zero (v, omega) / (v, steering rate) for the
    kinematic plants; for dynamic unicycles the force and torque that bring (v, omega) to zero at
    the end of the period (under (3.21) a held F changes v by F dt / m)."""
    b = state.shape[0]
    if rows is None or not rows.dynamic.any():
        return np.zeros(b), np.zeros(b)
    return -rows.mass_kg * state[:, 3] / dt, -rows.inertia_kg_m2 * state[:, 4] / dt


def _ragged(states: Sequence[object]) -> bool:
    """Rows of different lengths (x, y, theta for one robot, x, y, theta, phi for another)."""
    return len({len(r) for r in states if isinstance(r, list | tuple)}) > 1


class SimulatedPlants:
    """B robots of any plants behind the Plant protocol (swarm.core.plant): pose, state, command, displace.

    command(u1, u2, dt) takes each robot's own inputs (see the module docstring); the actuator
    limits clip (v, omega) or (v, steering rate) of the kinematic plants (the dynamic unicycle's
    force and torque are not limited). `error_bound_m` accumulates each robot's integration error
    bound, `stop_hits` counts the periods in which a car-like met its steering stop.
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
        if not self.rows.dynamic.any():
            a, b = self.limits.apply(a, b)
        s = step(self.rows, self._s, np.broadcast_to(a, (self.rows.size,)), np.broadcast_to(b, (self.rows.size,)), dt)
        self._s = s.state
        self.error_bound_m += s.error_bound_m
        self.stop_hits += s.stop_hit

    def displace(self, b: int, dx: float, dy: float) -> None:
        self._s[b, 0] += dx
        self._s[b, 1] += dy


__all__ = ["CARLIKE", "DYNAMIC", "UNICYCLE", "PlantRows", "PlantStep", "SimulatedPlants", "halt_inputs", "rate", "step"]
