"""Desired robot states from the virtual centre and the shape: (4.2) and (3.4), exactly."""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm.core.geometry import FloatArray, perp, rotate, rotate_inverse, wrap_angle
from swarm.core.reference.shape import ConstantShape, SinusoidalShape
from swarm.core.reference.trajectory import CentreState, Circle, Line, Piecewise, Sinusoid, centre_state

HeadingMode = Literal["forward", "reversible"]
Trajectory = Circle | Line | Sinusoid | Piecewise
Shape = ConstantShape | SinusoidalShape
BoolArray = NDArray[np.bool_]

#: Below this squared speed (m^2/s^2) the desired heading rate is taken from the centre alone.
_STOPPED_SPEED2 = 1e-18
#: The reversible branch is followed along the fixed grid t_j = j * _BRANCH_STEP_S from t = 0.
_BRANCH_STEP_S = 1e-3
#: Grid points the branch table is extended by at least, per extension (~2 s of reference).
_BRANCH_CHUNK = 2048


@dataclass(frozen=True)
class DesiredStates:
    """q_i^d, v_i^d, omega_i^d for every robot at times t: p (T, N, 2), the rest (T, N)."""

    p: FloatArray
    theta: FloatArray
    v: FloatArray
    omega: FloatArray


def desired_states(
    trajectory: Trajectory, shape: Shape, t: ArrayLike, heading: HeadingMode = "forward"
) -> DesiredStates:
    """Desired states (4.2) with feedforward inputs (3.4), evaluated analytically.

    ``heading = "forward"`` is the thesis's choice: theta_i^d = atan2 of the desired velocity
    p_i^d' and v_i^d = |p_i^d'| >= 0 of (3.4). Where p_i^d' passes through zero (Section 6.4:
    the centre turns inside the formation's arms) that heading jumps by pi.

    The no-side-slip constraint x' sin theta - y' cos theta = 0 (Section 3.1, with (3.3)) fixes
    theta_i^d only modulo pi. ``"reversible"`` sets theta_i^d = atan2(p_i^d') + b_i pi and
    v_i^d = (-1)^b_i |p_i^d'|, the branch b_i chosen for continuity: theta_i^d is the lift of
    that direction modulo pi, continuous wherever p_i^d' != 0 and also through a zero that p_i^d'
    crosses, where v_i^d changes sign instead. No rule on the state at t alone can pick that lift
    in general (the direction can turn by pi between two zeros, so the same state needs either
    branch), so it is decided by continuity along the path from t = 0:

    - at t = 0, theta_i^d lies within +-pi/2 of the centre's heading theta_vc^d(0);
    - on the grid t_j = j h (h = 1 ms, independent of the times asked for) b flips exactly
      where the direction of p_i^d' reverses between t_j and t_{j+1};
    - between grid points, b keeps theta_i^d within pi/2 of its value at t_j (closest branch).

    So the result at t depends on (trajectory, shape, t) alone: one t, any time grid, an agent's
    B = 1 and the simulator's B = N give the same theta_i^d. b changes only where |v_i^d| dips
    so low that atan2(p_i^d') would turn by more than pi/2 within h (|v^d| below about
    h |p_i^d''|); elsewhere theta_i^d is continuous, and it equals the forward heading when
    p_i^d' never vanishes. (Choosing b by the sign of the velocity along theta_vc^d flipped
    theta_i^d by pi at non-zero speed whenever l_x != 0: issue 12.) omega_i^d is (3.4) in both
    modes. The branch table for (trajectory, shape) is cached; it is only ever extended.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    c, dp_world, ddp_world, p = _kinematics(trajectory, shape, t)
    rel = rotate_inverse(c.theta[:, None], dp_world)  # desired velocity in the centre's frame
    speed2 = np.sum(dp_world**2, axis=-1)
    num = ddp_world[..., 1] * dp_world[..., 0] - ddp_world[..., 0] * dp_world[..., 1]
    moving = speed2 > _STOPPED_SPEED2
    omega = np.where(moving, num / np.where(moving, speed2, 1.0), c.omega[:, None])
    speed = np.sqrt(speed2)
    if heading == "forward":
        theta = np.arctan2(dp_world[..., 1], dp_world[..., 0])
        v = speed
    else:
        backwards = _branches(trajectory, shape).at(t, dp_world)
        rel_heading = np.arctan2(rel[..., 1], rel[..., 0])
        theta = c.theta[:, None] + wrap_angle(rel_heading + np.where(backwards, np.pi, 0.0))
        v = np.where(backwards, -speed, speed)
    return DesiredStates(p, wrap_angle(theta), v, omega)


def _kinematics(
    trajectory: Trajectory, shape: Shape, times: ArrayLike
) -> tuple[CentreState, FloatArray, FloatArray, FloatArray]:
    """The centre's state, p_i^d' and p_i^d'' (world frame) and p_i^d (4.2) at times (T,)."""
    t = np.asarray(times, dtype=np.float64)
    c = centre_state(trajectory, t)
    s = shape.evaluate(t)
    th = c.theta[:, None]
    w = c.omega[:, None, None]
    dw = c.domega[:, None, None]
    # Velocity and acceleration of the desired point, in the centre's frame (b) and the world.
    b = w * perp(s.l) + s.dl
    db = dw * perp(s.l) + w * perp(s.dl) + s.ddl
    dp_world = c.dp[:, None, :] + rotate(th, b)
    ddp_world = c.ddp[:, None, :] + rotate(th, w * perp(b) + db)
    return c, dp_world, ddp_world, c.p[:, None, :] + rotate(th, s.l)


def _directions(trajectory: Trajectory, shape: Shape, j: NDArray[np.int64], carry: FloatArray) -> FloatArray:
    """Unit directions of p_i^d' at t_j (J, N, 2); where stopped, the last one before (or `carry`)."""
    c, dp, _, _ = _kinematics(trajectory, shape, j * _BRANCH_STEP_S)
    speed2 = np.sum(dp**2, axis=-1)
    moving = speed2 > _STOPPED_SPEED2
    u = np.concatenate([carry[None], dp / np.sqrt(np.where(moving, speed2, 1.0))[..., None]])
    valid = np.concatenate([np.ones((1, u.shape[1]), dtype=bool), moving])
    last = np.maximum.accumulate(np.where(valid, np.arange(u.shape[0])[:, None], 0), axis=0)
    return np.take_along_axis(u, last[..., None], axis=0)[1:]


class _Branches:
    """b_i along t_j = j h for one (trajectory, shape): b_i(0) and the j where b_i flips."""

    def __init__(self, trajectory: Trajectory, shape: Shape) -> None:
        self.refs = (weakref.ref(trajectory), weakref.ref(shape))
        heading = centre_state(trajectory, np.zeros(1)).theta[0]
        ahead = np.array([[np.cos(heading), np.sin(heading)]] * shape.size)
        self.end = 0  # grid index the table reaches
        self.u_end = _directions(trajectory, shape, np.zeros(1, dtype=np.int64), ahead)[0]
        self.b0 = np.sum(self.u_end * ahead, axis=-1) < 0  # within +-pi/2 of theta_vc^d(0)
        self.flips: list[NDArray[np.int64]] = [np.zeros(0, dtype=np.int64)] * shape.size
        self.u_flip: list[FloatArray] = [np.zeros((0, 2))] * shape.size  # the direction at each t_j
        self.lock = threading.Lock()

    def extend(self, j_to: int) -> None:
        """Follow the branch on to t_j for j >= j_to, _BRANCH_CHUNK grid points at a time."""
        traj, shape = self.refs[0](), self.refs[1]()
        assert traj is not None and shape is not None
        while self.end < j_to:
            target = self.end + _BRANCH_CHUNK
            u = _directions(traj, shape, np.arange(self.end + 1, target + 1), self.u_end)
            u = np.concatenate([self.u_end[None], u])
            k, i = np.nonzero(np.sum(u[1:] * u[:-1], axis=-1) < 0)  # reversal between t_j and t_j+1
            for r in np.unique(i):
                self.flips[r] = np.concatenate([self.flips[r], self.end + k[i == r]])
                self.u_flip[r] = np.concatenate([self.u_flip[r], u[k[i == r], r]])
            self.end, self.u_end = target, u[-1]

    def at(self, t: FloatArray, dp: FloatArray) -> BoolArray:
        """b (T, N) at times t (T,) where the desired velocities are dp (T, N, 2)."""
        j = np.maximum(np.floor(t / _BRANCH_STEP_S).astype(np.int64), 0)
        j = j - (j * _BRANCH_STEP_S > t) + ((j + 1) * _BRANCH_STEP_S <= t)  # t_j <= t < t_j+1
        j = np.maximum(j, 0)
        with self.lock:
            if j.max() >= self.end:
                self.extend(int(j.max()) + 1)
            flips, u_flip = list(self.flips), list(self.u_flip)
        b = np.broadcast_to(self.b0, dp.shape[:2]).copy()
        for r, f in enumerate(flips):
            if f.size == 0:
                continue
            before = np.searchsorted(f, j)  # flips between t_0 and t_j
            k = np.minimum(before, f.size - 1)
            inside = (f[k] == j) & (t > j * _BRANCH_STEP_S)  # t lies in an interval that reverses
            away = np.sum(dp[:, r] * u_flip[r][k], axis=-1) < 0  # the branch closest to b(t_j)
            b[:, r] ^= (before % 2 == 1) ^ (inside & away)
        return b


_TABLES: dict[tuple[int, int], _Branches] = {}
_TABLES_LOCK = threading.Lock()


def _branches(trajectory: Trajectory, shape: Shape) -> _Branches:
    """The branch table of these very objects (models are frozen), made on first use."""
    key = (id(trajectory), id(shape))
    with _TABLES_LOCK:
        table = _TABLES.get(key)
        if table is None or table.refs[0]() is not trajectory or table.refs[1]() is not shape:
            for k in [k for k, v in _TABLES.items() if v.refs[0]() is None or v.refs[1]() is None]:
                del _TABLES[k]
            table = _TABLES[key] = _Branches(trajectory, shape)
        return table
