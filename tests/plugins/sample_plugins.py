"""Plug-ins for the tests of tests/plugins: a good law, a law that fails at run time, and one of
each kind of bad law and plant (docs/api.md, Plug-ins says what each gets wrong)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from swarm.core.geometry import FloatArray
from swarm.core.laws.protocol import LawInputs


class Follow:
    """v = v_d + k e . h(theta), omega = omega_d + k_theta theta_e + k_c sum_j theta_e_j (neighbours)."""

    plants: ClassVar[tuple[str, ...]] = ("unicycle",)

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid", frozen=True)
        k: float = Field(1.0, gt=0)
        k_theta: float = Field(1.0, gt=0)
        k_c: float = 0.0

    def __init__(self, params: Params) -> None:
        self.p = params

    def __call__(self, x: LawInputs) -> tuple[FloatArray, FloatArray]:
        heading = np.stack((np.cos(x.theta), np.sin(x.theta)), axis=-1)
        v = x.v_d + self.p.k * np.sum(x.e * heading, axis=-1)
        coupled = np.sum(np.where(x.nbrs.index >= 0, x.nbrs.theta_e, 0.0), axis=1)
        return v, x.omega_d + self.p.k_theta * x.theta_e + self.p.k_c * coupled


class Flaky(Follow):
    """Follow, until t >= fail_at_s: then it raises for the robots `robots` (ids)."""

    class Params(Follow.Params):
        fail_at_s: float = 5.0
        robots: list[int] = [2]

    def __init__(self, params: Params) -> None:
        super().__init__(params)
        self.fail = params

    def __call__(self, x: LawInputs) -> tuple[FloatArray, FloatArray]:
        failing = np.isin(x.robots + 1, self.fail.robots)
        if x.t >= self.fail.fail_at_s and failing.any():
            raise RuntimeError(f"sensor of robot(s) {sorted((x.robots[failing] + 1).tolist())} gone")
        return super().__call__(x)


class NoCall:
    """A law class without __call__."""

    plants: ClassVar[tuple[str, ...]] = ("unicycle",)


class WrongShape(Follow):
    """Returns (B, 2) for u1."""

    def __call__(self, x: LawInputs) -> tuple[FloatArray, FloatArray]:
        v, w = super().__call__(x)
        return np.stack((v, v), axis=-1), w


class NaNFromStart(Follow):
    """Returns NaN for omega of every robot."""

    def __call__(self, x: LawInputs) -> tuple[FloatArray, FloatArray]:
        v, w = super().__call__(x)
        return v, w * np.nan


class ReadsSpeed(Follow):
    """Declares a neighbour field the wire does not carry into the slots."""

    reads: ClassVar[tuple[str, ...]] = ("v",)


class Point:
    """A holonomic point robot: (u1, u2) are the world-frame velocity (x', y'); theta turns to the
    direction of motion at rate k (a unicycle law commands it as if (v, omega) were... not: it
    drives only laws written for it)."""

    kind: ClassVar[str] = "point"
    state: ClassVar[tuple[str, ...]] = ("x", "y", "theta")

    def step(self, state: FloatArray, u1: FloatArray, u2: FloatArray, dt: float) -> FloatArray:
        out = state.copy()
        out[:, 0] += u1 * dt
        out[:, 1] += u2 * dt
        return out

    def rate(self, state: FloatArray, u1: FloatArray, u2: FloatArray) -> FloatArray:
        return np.stack((u1, u2, 0.0 * u1), axis=-1)


class PointLaw:
    """Drives a Point to its desired position: velocity = k e + the reference's velocity."""

    plants: ClassVar[tuple[str, ...]] = ("point",)

    def __call__(self, x: LawInputs) -> tuple[FloatArray, FloatArray]:
        vel = x.v_d[:, None] * np.stack((np.cos(x.theta_d), np.sin(x.theta_d)), axis=-1) + 2.0 * x.e
        return vel[:, 0], vel[:, 1]


class PointNoRate:
    """A plant class without rate()."""

    kind: ClassVar[str] = "point"
    state: ClassVar[tuple[str, ...]] = ("x", "y", "theta")

    def step(self, state: FloatArray, u1: FloatArray, u2: FloatArray, dt: float) -> FloatArray:
        return state
