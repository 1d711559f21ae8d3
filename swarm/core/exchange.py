"""What a tick exchanges and produces: the data types of swarm.core.step (its docstring says who
publishes what). Observation: a robot's states and errors at t_k; Neighbours: the neighbour slots
built from what the neighbours published; Sensed: the positions the safety filter sees;
SpeedStage: the first half of a two-exchange tick; Commands: the tick's inputs and next states.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from swarm.core.geometry import FloatArray
from swarm.core.graph import BoolArray

IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Observation:
    """Robots' states at t and what follows from them: all (B, ...) arrays."""

    t: float
    q: FloatArray  # (B, 3)
    p_d: FloatArray  # (B, 2)
    theta_d: FloatArray
    v_d: FloatArray
    omega_d: FloatArray
    e: FloatArray  # (B, 2), (4.3)
    theta_e: FloatArray  # (B,), wrapped to (-pi, pi]
    # GeneralCore only (None for the Chapter 4 core, whose state is the pose q):
    state: FloatArray | None = None  # (B, W) full plant states (swarm.core.plants)
    error_rate: FloatArray | None = None  # (B, 3) robot-frame error rates (3.6) (cascade-dynamic: published)
    dv_d: FloatArray | None = None  # (B,) d/dt v_i^d ((3.28), (5.35))
    domega_d: FloatArray | None = None  # (B,) d/dt omega_i^d ((3.28); car-likes: theta_i^d'')


def _flat_slots(per_robot: Sequence[Sequence[Sequence[float]]], k: int, empty: Sequence[float]) -> FloatArray:
    """(B, k, width): each robot's rows in its first slots, `empty` in the rest. One flat list and
    one array (not B k element assignments, nor a nested-list conversion): on every agent's tick."""
    values: list[float] = []
    extend = values.extend
    for row in per_robot:
        for v in row:
            extend(v)
        extend(list(empty) * (k - len(row)))
    return np.array(values, dtype=float).reshape(len(per_robot), k, len(empty))


def _slots(per_robot: Sequence[Sequence[Sequence[float]]], k: int, width: int) -> FloatArray:
    return _flat_slots(per_robot, k, [0.0] * width)


@dataclass(frozen=True)
class Neighbours:
    """The neighbour states each robot couples with this tick, in K slots per robot.

    index[b, k] is the 0-based formation index of robot b's k-th neighbour, -1 for an empty slot
    (its gains are zero, so padding is exact). The optional fields are what some laws need more
    (module docstring): the senders' headings theta_j (Chapter 3), their robot-frame error rates
    (cascade-dynamic) and their world-frame error rates e_j' (the second exchange, Chapter 5).
    """

    index: IntArray  # (B, K)
    e: FloatArray  # (B, K, 2)
    theta_e: FloatArray  # (B, K)
    theta: FloatArray | None = None  # (B, K)
    error_rate: FloatArray | None = None  # (B, K, 3)
    e_rate: FloatArray | None = None  # (B, K, 2)

    @staticmethod
    def none(b: int) -> Neighbours:
        return Neighbours(np.full((b, 0), -1, dtype=np.int64), np.zeros((b, 0, 2)), np.zeros((b, 0)))

    @staticmethod
    def from_lists(
        per_robot: Sequence[Sequence[tuple[int, float, float, float]]],
        theta: Sequence[Sequence[float]] | None = None,
        error_rate: Sequence[Sequence[Sequence[float]]] | None = None,
    ) -> Neighbours:
        """Slots from each robot's list of (0-based index, e_x, e_y, theta_e), padded to the longest;
        `theta` and `error_rate`: the same slots' theta_j and (x_j^e', y_j^e', theta_j^e')."""
        b, k = len(per_robot), max((len(r) for r in per_robot), default=0)
        slots = _flat_slots(per_robot, k, (-1.0, 0.0, 0.0, 0.0))
        index = slots[..., 0].astype(np.int64)  # small integers: exact through float
        e, th = slots[..., 1:3].copy(), slots[..., 3].copy()
        heading = None
        if theta is not None:
            flat: list[float] = []
            for row_theta in theta:
                flat.extend(row_theta)
                flat.extend([0.0] * (k - len(row_theta)))
            heading = np.array(flat, dtype=float).reshape(b, k)
        rates = None if error_rate is None else _slots(error_rate, k, 3)
        return Neighbours(index, e, th, heading, rates)

    def with_e_rate(self, per_robot: Sequence[Sequence[Sequence[float]]]) -> Neighbours:
        """The second exchange: each slot's e_j' (world frame, (e_rate_x, e_rate_y)), in slot order."""
        return replace(self, e_rate=_slots(per_robot, self.index.shape[1], 2))

    def with_e_rate_of(self, e_rate: FloatArray) -> Neighbours:
        """The second exchange when every robot's e_j' is at hand, (N, 2) by formation index (simulator)."""
        used = self.index >= 0
        return replace(self, e_rate=np.where(used[..., None], e_rate[np.where(used, self.index, 0)], 0.0))


@dataclass(frozen=True)
class Sensed:
    """Positions the safety filter sees: (B, K, 2) of the robots around each robot, which slots hold
    one (B, K), and their ages (B, K) in s (None: all fresh, as in lockstep)."""

    xy: FloatArray
    mask: BoolArray
    age: FloatArray | None = None

    @staticmethod
    def nearby(
        q: FloatArray, xy: FloatArray, radius_m: float, own: IntArray | None = None, age: FloatArray | None = None
    ) -> Sensed:
        """Slots for robots at poses q (B, 3) from candidates xy (M, 2) (ages (M,)): those within
        radius_m of each robot's axle centre, by increasing candidate index; own[b] is robot b's own
        index among the candidates (excluded), -1 if it is not one of them. Slots beyond the radius
        would change nothing in the filter; compact slots make it cheaper."""
        d = np.linalg.norm(q[:, None, :2] - xy[None, :, :], axis=-1)
        near = d <= radius_m
        if own is not None:
            among = np.flatnonzero(own >= 0)
            near[among, own[among]] = False
        k = int(near.sum(axis=1).max(initial=0))
        order = np.argsort(~near, axis=1, kind="stable")[:, :k]  # the near ones first, by index
        mask = np.take_along_axis(near, order, axis=1)
        ages = None if age is None else np.where(mask, np.asarray(age)[order], 0.0)
        return Sensed(xy[order], mask, ages)


@dataclass(frozen=True)
class SafetyOutcome:
    """What the safety filter did this tick, per robot (B,): changed the input, met every barrier,
    and the smallest barrier value over the sensed neighbours (m, inf if none)."""

    active: BoolArray
    feasible: BoolArray
    h_min: FloatArray


@dataclass(frozen=True)
class SpeedStage:
    """The first half of a two-exchange tick: the speeds after the limits and what each robot
    publishes in the second exchange, its world-frame error rate e_b' (B, 2)."""

    v: FloatArray
    v_applied: FloatArray
    e_rate: FloatArray


@dataclass(frozen=True)
class Commands:
    """The tick's inputs and where they take the robots.

    For dynamic unicycles v, omega (and the applied ones) are the measured velocities at t_k and
    the law's inputs are force, torque.
    """

    v: FloatArray  # (B,) commanded by the law
    omega: FloatArray
    v_applied: FloatArray  # after the actuator limits (and the safety filter)
    omega_applied: FloatArray
    q_next: FloatArray | None  # (B, W) at t + dt (W = 3: the pose); None if act was told not to predict
    force: FloatArray | None = None  # (B,) N, dynamic unicycles
    torque: FloatArray | None = None  # (B,) N m
    safety: SafetyOutcome | None = None

    def plant_inputs(self) -> tuple[FloatArray, FloatArray]:
        """What the plants take: (v, omega), (v, steering rate) or (F, tau) (swarm.core.plants)."""
        if self.force is not None and self.torque is not None:
            return self.force, self.torque
        return self.v_applied, self.omega_applied


__all__ = ["Commands", "Neighbours", "Observation", "SafetyOutcome", "Sensed", "SpeedStage"]
