"""Virtual-centre trajectories q_vc^d(t) as validated data, with analytic derivatives.

Every kind returns the position and its first three time derivatives in closed form, so the
desired robot states (4.2) and feedforward inputs (3.4) derived from them are exact.
The virtual centre's heading is always the direction of its path's tangent (docs/theory.md §7.1:
the angle printed in (4.66) is not the direction of motion of the printed x, y).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from swarm.core.geometry import FloatArray, cosc, sinc

Vec2 = tuple[float, float]


@dataclass(frozen=True)
class PathDerivatives:
    """p and its derivatives at times t, each of shape (T, 2)."""

    p: FloatArray
    dp: FloatArray
    ddp: FloatArray
    dddp: FloatArray


class _Model(BaseModel):
    """The validated-data base of the trajectories and of the shapes (swarm.core.reference.shape)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Circle(_Model):
    """p(t) = centre + radius (cos phi, sin phi), phi = phase + rate t, as in (4.66) and (4.68).

    A negative rate runs clockwise. (4.66) is centre (3.5, 0.5), radius 3, rate -0.13,
    phase pi; (4.68) is centre (0.9, 0), radius 0.1, rate -0.1, phase 0.
    """

    kind: Literal["circle"] = "circle"
    centre: Vec2
    radius_m: float = Field(gt=0)
    rate_rad_s: float
    phase_rad: float = 0.0

    @model_validator(mode="after")
    def _moving(self) -> Circle:
        if self.rate_rad_s == 0:
            raise ValueError("circle: rate_rad_s must be non-zero (the virtual centre must move)")
        return self

    def breakpoints(self, t_end: float) -> list[float]:
        return []

    def kinematics(self, t: FloatArray) -> PathDerivatives:
        w, r = self.rate_rad_s, self.radius_m
        phi = self.phase_rad + w * np.asarray(t, dtype=float)
        c, s = np.cos(phi), np.sin(phi)
        u = np.stack((c, s), axis=-1)
        du = np.stack((-s, c), axis=-1)
        centre = np.asarray(self.centre, dtype=float)
        return PathDerivatives(centre + r * u, r * w * du, -r * w**2 * u, -r * w**3 * du)


class Line(_Model):
    """p(t) = start + velocity t, as in (4.67)."""

    kind: Literal["line"] = "line"
    start: Vec2
    velocity_m_s: Vec2

    @model_validator(mode="after")
    def _moving(self) -> Line:
        if math.hypot(*self.velocity_m_s) == 0:
            raise ValueError("line: velocity_m_s must be non-zero (the virtual centre must move)")
        return self

    def breakpoints(self, t_end: float) -> list[float]:
        return []

    def kinematics(self, t: FloatArray) -> PathDerivatives:
        t = np.asarray(t, dtype=float)[..., None]
        v = np.asarray(self.velocity_m_s, dtype=float)
        zero = np.zeros_like(t * v)
        return PathDerivatives(np.asarray(self.start) + v * t, v + zero, zero, zero)


class Sinusoid(_Model):
    """x = x0 + vx t, y = y0 + vy t + A sin(w t + phase): (3.56)-(3.57) and Section 6.4.

    (3.56)-(3.57): start (-1.2, -0.7), velocity (0.05, 0.025), A = 0.1, w = 0.3, phase pi/2.
    Section 6.4: start (0, 0), velocity (0.025, 0), A = 0.015, w = pi/6, phase 0.
    """

    kind: Literal["sinusoid"] = "sinusoid"
    start: Vec2
    velocity_m_s: Vec2
    amplitude_m: float
    frequency_rad_s: float
    phase_rad: float = 0.0

    @model_validator(mode="after")
    def _moving(self) -> Sinusoid:
        if self.velocity_m_s[0] == 0:
            raise ValueError("sinusoid: velocity_m_s[0] must be non-zero so that the path never stops")
        return self

    def breakpoints(self, t_end: float) -> list[float]:
        return []

    def kinematics(self, t: FloatArray) -> PathDerivatives:
        t = np.asarray(t, dtype=float)
        a, w = self.amplitude_m, self.frequency_rad_s
        arg = w * t + self.phase_rad
        s, c = np.sin(arg), np.cos(arg)
        vx, vy = self.velocity_m_s
        x0, y0 = self.start
        one = np.ones_like(t)
        zero = np.zeros_like(t)
        return PathDerivatives(
            np.stack((x0 + vx * t, y0 + vy * t + a * s), axis=-1),
            np.stack((vx * one, vy + a * w * c), axis=-1),
            np.stack((zero, -a * w**2 * s), axis=-1),
            np.stack((zero, -a * w**3 * c), axis=-1),
        )


class LineSegment(_Model):
    kind: Literal["line"] = "line"
    length_m: float = Field(gt=0)


class ArcSegment(_Model):
    """An arc of the given radius turning by angle_rad (positive: to the left)."""

    kind: Literal["arc"] = "arc"
    radius_m: float = Field(gt=0)
    angle_rad: float

    @model_validator(mode="after")
    def _turns(self) -> ArcSegment:
        if self.angle_rad == 0:
            raise ValueError("arc segment: angle_rad must be non-zero")
        return self


Segment = Annotated[LineSegment | ArcSegment, Field(discriminator="kind")]


class Piecewise(_Model):
    """A path of lines and arcs driven at constant speed (Section 4.2.5: omega_vc^d may jump).

    With loop = true the segment list repeats (a rounded rectangle is four lines and four
    quarter arcs). Without it, the path must be long enough for the run.
    """

    kind: Literal["piecewise"] = "piecewise"
    start: Vec2
    heading_rad: float = 0.0
    speed_m_s: float = Field(gt=0)
    segments: list[Segment] = Field(min_length=1)
    loop: bool = True

    def _segment_table(self) -> list[tuple[float, float, float, float, float, float]]:
        """(s0, length, x0, y0, heading0, curvature) for each segment."""
        table = []
        s0, x, y, h = 0.0, *self.start, self.heading_rad
        for seg in self.segments:
            if isinstance(seg, LineSegment):
                length, k = seg.length_m, 0.0
                x1, y1, h1 = x + length * math.cos(h), y + length * math.sin(h), h
            else:
                length = seg.radius_m * abs(seg.angle_rad)
                k = math.copysign(1.0 / seg.radius_m, seg.angle_rad)
                h1 = h + seg.angle_rad
                x1 = x + (math.sin(h1) - math.sin(h)) / k
                y1 = y - (math.cos(h1) - math.cos(h)) / k
            table.append((s0, length, x, y, h, k))
            s0, x, y, h = s0 + length, x1, y1, h1
        return table

    @property
    def length_m(self) -> float:
        s0, length, *_ = self._segment_table()[-1]
        return s0 + length

    def breakpoints(self, t_end: float) -> list[float]:
        """Times at which the curvature (so omega_vc^d) may jump."""
        table = self._segment_table()
        period = self.length_m / self.speed_m_s
        starts = [row[0] / self.speed_m_s for row in table]
        out: list[float] = []
        lap = 0
        while True:
            for s in starts:
                tb = lap * period + s
                if tb > t_end:
                    return [b for b in out if b > 0]
                out.append(tb)
            lap += 1
            if not self.loop:
                return [b for b in out if b > 0]

    def kinematics(self, t: FloatArray) -> PathDerivatives:
        t = np.asarray(t, dtype=float)
        s = self.speed_m_s * t
        if self.loop:
            s = np.mod(s, self.length_m)
        table = np.array(self._segment_table())
        idx = np.clip(np.searchsorted(table[:, 0], s, side="right") - 1, 0, len(table) - 1)
        rows = table[idx]
        ds = s - rows[..., 0]
        x0, y0, h0, k = rows[..., 2], rows[..., 3], rows[..., 4], rows[..., 5]
        h = h0 + k * ds
        a = k * ds  # heading change since the segment start; the arc chord in stable form
        px = x0 + ds * (np.cos(h0) * sinc(a) + np.sin(h0) * cosc(a))
        py = y0 + ds * (np.sin(h0) * sinc(a) - np.cos(h0) * cosc(a))
        v = self.speed_m_s
        tangent = np.stack((np.cos(h), np.sin(h)), axis=-1)
        normal = np.stack((-np.sin(h), np.cos(h)), axis=-1)
        kk = k[..., None]
        p = np.stack((px, py), axis=-1)
        return PathDerivatives(p, v * tangent, v**2 * kk * normal, -(v**3) * kk**2 * tangent)

    def _end_pose(self) -> tuple[float, float, float]:
        s0, length, x, y, h, k = self._segment_table()[-1]
        if k == 0:
            return x + length * math.cos(h), y + length * math.sin(h), h
        h1 = h + k * length
        return x + (math.sin(h1) - math.sin(h)) / k, y - (math.cos(h1) - math.cos(h)) / k, h1

    @model_validator(mode="after")
    def _closed_if_looping(self) -> Piecewise:
        if self.loop:
            x, y, h = self._end_pose()
            gap = math.hypot(x - self.start[0], y - self.start[1])
            turn = (h - self.heading_rad) / (2 * math.pi)
            if gap > 1e-9 or abs(turn - round(turn)) > 1e-9:
                raise ValueError(
                    f"piecewise: loop = true but the segments end {gap:.3g} m from the start "
                    f"(heading off by {h - self.heading_rad:.3g} rad); close the path or set loop = false"
                )
        return self


Trajectory = Annotated[Circle | Line | Sinusoid | Piecewise, Field(discriminator="kind")]


@dataclass(frozen=True)
class CentreState:
    """The virtual centre's desired pose and its derivatives at times t, each (T,) or (T, 2)."""

    p: FloatArray
    dp: FloatArray
    ddp: FloatArray
    theta: FloatArray
    omega: FloatArray
    domega: FloatArray


def centre_state(traj: Circle | Line | Sinusoid | Piecewise, t: FloatArray) -> CentreState:
    """theta_vc^d from the tangent, omega_vc^d by (3.4) applied to the centre, and its rate."""
    k = traj.kinematics(np.asarray(t, dtype=float))
    dx, dy = k.dp[..., 0], k.dp[..., 1]
    ddx, ddy = k.ddp[..., 0], k.ddp[..., 1]
    dddx, dddy = k.dddp[..., 0], k.dddp[..., 1]
    speed2 = dx * dx + dy * dy
    num = ddy * dx - ddx * dy
    omega = num / speed2
    dnum = dddy * dx - dddx * dy
    domega = (dnum * speed2 - num * 2.0 * (dx * ddx + dy * ddy)) / speed2**2
    theta = np.arctan2(dy, dx)
    return CentreState(k.p, k.dp, k.ddp, theta, omega, domega)
