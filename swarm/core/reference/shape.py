"""Formation shapes l_i^d(t) in the virtual centre's frame, with analytic derivatives."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from swarm.core.geometry import FloatArray
from swarm.core.reference.trajectory import Vec2, _Model


@dataclass(frozen=True)
class ShapeDerivatives:
    """l_i^d and its first two derivatives at times t, each of shape (T, N, 2)."""

    l: FloatArray
    dl: FloatArray
    ddl: FloatArray


class ConstantShape(_Model):
    """Constant offsets l_i^d, one [x, y] per robot in id order (e.g. Section 4.3.1's triangle)."""

    kind: Literal["constant"] = "constant"
    offsets_m: list[Vec2] = Field(min_length=1)

    @property
    def size(self) -> int:
        return len(self.offsets_m)

    def robots(self, indices: Sequence[int]) -> ConstantShape:
        """The offsets of robots `indices` (0-based) alone: what an agent or a host evaluates each tick."""
        return ConstantShape(offsets_m=[self.offsets_m[i] for i in indices])

    def evaluate(self, t: FloatArray) -> ShapeDerivatives:
        t = np.asarray(t, dtype=float)
        base = np.asarray(self.offsets_m, dtype=float)
        l = np.broadcast_to(base, (*t.shape, *base.shape)).copy()
        zero = np.zeros_like(l)
        return ShapeDerivatives(l, zero, zero.copy())


class SinusoidalShape(_Model):
    """l_i^d(t) = offset_i + amplitude_i sin(frequency_i t + phase_i), Section 4.3.2.

    Section 4.3.2: offsets (0,-0.5), (0,0), (0,0.5); amplitudes (0,-0.2), (0,0), (0,0.2);
    frequency 0.25 rad/s.
    """

    kind: Literal["sinusoidal"] = "sinusoidal"
    offsets_m: list[Vec2] = Field(min_length=1)
    amplitudes_m: list[Vec2]
    frequency_rad_s: float | list[float]
    phase_rad: float | list[float] = 0.0

    @model_validator(mode="after")
    def _sizes(self) -> SinusoidalShape:
        n = len(self.offsets_m)
        for name in ("amplitudes_m", "frequency_rad_s", "phase_rad"):
            value = getattr(self, name)
            if isinstance(value, list) and len(value) != n:
                raise ValueError(f"sinusoidal shape: {name} has {len(value)} entries, offsets_m has {n}")
        return self

    @property
    def size(self) -> int:
        return len(self.offsets_m)

    def robots(self, indices: Sequence[int]) -> SinusoidalShape:
        """The terms of robots `indices` (0-based) alone: what an agent or a host evaluates each tick."""

        def pick(v: float | list[float]) -> float | list[float]:
            return [v[i] for i in indices] if isinstance(v, list) else v

        return SinusoidalShape(
            offsets_m=[self.offsets_m[i] for i in indices],
            amplitudes_m=[self.amplitudes_m[i] for i in indices],
            frequency_rad_s=pick(self.frequency_rad_s),
            phase_rad=pick(self.phase_rad),
        )

    def evaluate(self, t: FloatArray) -> ShapeDerivatives:
        t = np.asarray(t, dtype=float)[..., None]
        n = self.size
        w = np.broadcast_to(np.asarray(self.frequency_rad_s, dtype=float), (n,))
        ph = np.broadcast_to(np.asarray(self.phase_rad, dtype=float), (n,))
        amp = np.asarray(self.amplitudes_m, dtype=float)
        arg = w * t + ph
        s, c = np.sin(arg)[..., None], np.cos(arg)[..., None]
        wn = w[:, None]
        base = np.asarray(self.offsets_m, dtype=float)
        return ShapeDerivatives(base + amp * s, amp * wn * c, -amp * wn**2 * s)


Shape = Annotated[ConstantShape | SinusoidalShape, Field(discriminator="kind")]
