"""One control tick for B robots at once: the pure core every runner shares.

A tick at t_k has two halves around the exchange of states:

    observe(t_k, state)      desired states (4.2), (3.4) -> own errors e_i (4.3), theta_i^e (wrapped)
                             -> what each robot publishes
    act(obs, neighbours, dt) the neighbours' errors in slots -> the law -> actuator limits (3.35)
                             -> [the safety filter] -> the plant integrated exactly over dt

The centralised simulator runs it with B = N and every robot visible (neighbours chosen by the
graph); an agent runs it with B = 1, a host with B = its robots, neighbours from what they hear.
Nothing here knows of Zenoh, asyncio or a wall clock. `Scenario.core(indices)` builds the core:
this module's FormationCore for the Chapter 4 laws on unicycles (the runtime's hot path, kept as
it was), swarm.core.general.GeneralCore (a subclass, same calls) for the Chapter 3 and Chapter 5
laws, mixed formations and plug-ins. Every law is an object of the Law protocol
(swarm.core.laws.protocol), resolved by swarm.core.registry, called once per tick for the robots
that share it. `Scenario.plants(indices, states)` builds the matching plants.

What a runner must call, per law (the simulators in swarm.sim do exactly this)
------------------------------------------------------------------------------
Every law: `state = plants.state` ((B, W): (x, y, theta) for unicycles, (x, y, theta, phi) with
car-likes, (x, y, theta, v, omega) for dynamic unicycles; swarm.core.plants), then
`obs = core.observe(t, state, desired, k)`, publish, gather the neighbours, then
`cmd = core.act(obs, nbrs, dt[, sensed])` and `plants.command(*cmd.plant_inputs(), dt)`.
What each robot b publishes and each receiver puts in the slots (Neighbours):

- Chapter 4 laws: e = obs.e[b], theta_e = obs.theta_e[b] (AgentState e_x, e_y, theta_e, as now);
  `Neighbours.from_lists([(j - 1, e_x, e_y, theta_e), ...])`.
- cascade-kinematic (3.7), cascade-saturated (3.38): the same fields and the sender's heading
  theta_j (AgentState.theta = obs.q[b, 2], already sent): `from_lists(rows, theta=...)`. The core
  rotates e_j by theta_j itself (never by the receiver's heading), as the simulator does.
- cascade-dynamic (3.28): also the sender's robot-frame error rates (3.6), obs.error_rate[b]
  (3 floats: AgentState.error_rate), which follow from its measured velocities at t_k, so one
  exchange still suffices: `from_lists(rows, theta=..., error_rate=...)`. cmd.plant_inputs() are
  (F, tau); cmd.v, cmd.omega report the measured velocities, and AgentState.v/omega carry them.
- carlike-backstepping, carlike-pure-coordination, and every robot of a formation that contains a
  car-like (core.exchanges == 2): TWO exchanges per tick, both at t_k.
    1. publish e, theta_e (and phi = obs.state[b, 3] for logs: AgentState.extra);
       nbrs = from_lists(rows); `half = core.act_speed(obs, nbrs)`: each robot's speed (5.19)
       (a Chapter 4 robot: its law's v) after the limits, and its world-frame error rate
       e_b' = p_b^d' - v_b (cos theta_b, sin theta_b), half.e_rate[b] (2 floats);
    2. publish half.e_rate[b] (AgentState.e_rate, 2 floats, with stage = 1 and the same tick);
       wait for the neighbours' (lockstep: the second barrier of the tick);
       nbrs2 = nbrs.with_e_rate([[(ex', ey') per slot, in nbrs' slot order], ...]);
       `cmd = core.act(obs, nbrs2, dt)`: the steering rate (5.36) from the neighbours' e_j' at the
       same instant (act recomputes the speed from the same inputs: the same bits as half.v).
  A runtime with one exchange only would have to use the previous tick's e_j': a one-tick delay
  that the theorem does not cover. The simulators do both exchanges at the same instant.
- [safety] (kinematic unicycles only): `act(obs, nbrs, dt, sensed=Sensed(xy, mask, age))` with the
  positions (AgentState x, y) of every robot heard, not only graph neighbours, and their ages
  (mission time minus the sample's t; zero in lockstep); the filter ignores those beyond its
  sensing radius. cmd.safety says which robots it changed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from swarm.core.errors import heading_error, tracking_error
from swarm.core.exchange import Commands, IntArray, Neighbours, Observation, SafetyOutcome, Sensed, SpeedStage
from swarm.core.gains import FormationGains
from swarm.core.geometry import FloatArray
from swarm.core.graph import BoolArray, in_range
from swarm.core.laws import LawConfig, LocalGains
from swarm.core.laws.chapter5.backstepping import world_error_rate
from swarm.core.laws.protocol import LawInputs, PerRobot
from swarm.core.plant import ActuatorLimits, unicycle_rate, unicycle_step
from swarm.core.reference import DesiredStates, HeadingMode, Shape, Trajectory, desired_states
from swarm.core.registry import BoundLaw, bind_law
from swarm.core.safety import SafetyConfig, safe_inputs


@dataclass(frozen=True)
class LawFailure:
    """Robot `index` (0-based in the formation) halted at t: its law `law` raised or returned
    non-finite inputs (`reason`). swarm.core.general.GeneralCore reports them."""

    index: int
    law: str
    t: float
    reason: str


class FormationCore:
    """The law, the reference and the gain rows of B robots (0-based formation indices): the
    Chapter 4 laws on kinematic unicycles, with the safety filter if `safety` is given. The law
    (a LawConfig, or a law bound by swarm.core.registry) is called once per tick for all B."""

    #: Exchanges of states per tick (module docstring): 2 where car-likes need their neighbours' e_j'.
    exchanges = 1

    def __init__(
        self,
        law: LawConfig | BoundLaw,
        trajectory: Trajectory,
        shape: Shape,
        heading: HeadingMode,
        gains: FormationGains,
        limits: ActuatorLimits,
        indices: Sequence[int],
        safety: SafetyConfig | None = None,
    ) -> None:
        idx = np.asarray(list(indices), dtype=np.int64)
        self.law = law
        self.bound = bind_law(law)
        self.reads = frozenset(self.bound.reads)
        self.safety = safety
        self.trajectory = trajectory
        self.shape = shape.robots([int(i) for i in idx])  # l_i^d of these robots alone
        self.heading = heading
        self.limits = limits
        self.indices = idx
        # Copies of these robots' rows: views would keep the (N, N, 2) matrices alive.
        self.c_e = gains.c_e[idx].copy()
        self.c_theta = gains.c_theta[idx].copy()
        self.pair_sigma = gains.pair_sigma[idx].copy()  # (B, N, 2)
        self.pair_theta = gains.pair_theta[idx].copy()  # (B, N)
        self._gains_cache: tuple[tuple[tuple[int, ...], bytes], LocalGains] | None = None
        b, nan = idx.size, np.full(idx.size, np.nan)
        self._no_extras = PerRobot(np.zeros(b), np.zeros(b), np.zeros(b), np.zeros(b), nan, nan, nan)

    @property
    def size(self) -> int:
        return int(self.indices.size)

    @property
    def state_width(self) -> int:
        """W of the states observe takes (swarm.core.plants): 3, the pose."""
        return 3

    def desired(self, times: ArrayLike) -> DesiredStates:
        """Desired states (4.2), (3.4) of these robots at every time of `times` (T,), in one call."""
        return desired_states(self.trajectory, self.shape, np.asarray(times, dtype=float), self.heading)

    def observe(self, t: float, q: FloatArray, desired: DesiredStates | None = None, k: int = 0) -> Observation:
        """Desired states and own errors at t for the robots at q (B, 3); `desired`: the desired
        states over a time grid (self.desired) whose sample k is t, else they are evaluated at t."""
        d = desired if desired is not None else self.desired(np.array([t]))
        if desired is None:
            k = 0
        p_d, theta_d = d.p[k], d.theta[k]
        e = tracking_error(p_d, q[:, :2])
        theta_e = heading_error(theta_d, q[:, 2])
        return Observation(t, q, p_d, theta_d, d.v[k], d.omega[k], e, theta_e)

    def gains_for(self, nbrs: Neighbours) -> LocalGains:
        """Each robot's gains for its neighbour slots (zero for empty slots); the last tick's when
        the slots hold the same robots (a fixed graph's every tick: the gather costs µs per tick)."""
        key = (nbrs.index.shape, nbrs.index.tobytes())
        cached = self._gains_cache
        if cached is not None and cached[0] == key:
            return cached[1]
        gains = self._gather_gains(nbrs)
        self._gains_cache = (key, gains)
        return gains

    def _gather_gains(self, nbrs: Neighbours) -> LocalGains:
        used = nbrs.index >= 0
        j = np.where(used, nbrs.index, 0)
        rows = np.arange(self.size)[:, None]
        return LocalGains(
            c_e=self.c_e,
            c_theta=self.c_theta,
            c_sigma=self.pair_sigma[rows, j] * used[..., None],
            c_theta_pair=self.pair_theta[rows, j] * used,
        )

    def act(
        self, obs: Observation, nbrs: Neighbours, dt: float, sensed: Sensed | None = None, predict: bool = True
    ) -> Commands:
        """The law on the neighbours' errors, the limits, [the safety filter on `sensed`], and the
        exact plant step over dt (predict=False: not taken, q_next None; a runner whose plants
        integrate the inputs themselves needs no second integration)."""
        v, omega, v_app, w_app = self.inputs(obs, nbrs)
        if self.safety is None:
            return Commands(v, omega, v_app, w_app, unicycle_step(obs.q, v_app, w_app, dt) if predict else None)
        safe = self.filtered(obs.q, v_app, w_app, dt, sensed)
        q_next = unicycle_step(obs.q, safe.v, safe.omega, dt) if predict else None
        return Commands(v, omega, safe.v, safe.omega, q_next, safety=safe.outcome)

    def filtered(self, q: FloatArray, v: FloatArray, omega: FloatArray, dt: float, sensed: Sensed | None) -> _Filtered:
        """The safety filter (swarm.core.safety) on limited inputs of unicycles at poses q (B, 3)."""
        assert self.safety is not None
        if sensed is None:
            raise ValueError(
                "this formation runs the safety filter: act(obs, nbrs, dt, sensed=Sensed(xy, mask, age)) needs "
                "the positions of the robots around (all heard, not only the graph's neighbours)"
            )
        out = safe_inputs(q, v, omega, sensed.xy, sensed.mask, self.safety, self.limits, dt, sensed.age)
        return _Filtered(out.v, out.omega, SafetyOutcome(out.active, out.feasible, out.h_min))

    def act_speed(self, obs: Observation, nbrs: Neighbours) -> SpeedStage:
        """The first half of a two-exchange tick (module docstring); here for uniformity, since the
        Chapter 4 laws need one exchange: the limited speeds and each robot's e_b'."""
        v, _, v_app, _ = self.inputs(obs, nbrs)
        return SpeedStage(v, v_app, world_error_rate(obs.q[:, 2], obs.theta_e, obs.v_d, v_app))

    def state_rate(self, obs: Observation, nbrs: Neighbours) -> FloatArray:
        """The closed loop's state derivative (B, W) with the law evaluated continuously (continuous mode)."""
        _, _, v, omega = self.inputs(obs, nbrs)
        return unicycle_rate(obs.q, v, omega)

    def drain_failures(self) -> list[LawFailure]:
        """The law failures since the last call: none (the built-in Chapter 4 laws cannot fail;
        GeneralCore, which runs plug-ins, halts the robots whose law fails and lists them)."""
        return []

    def everyone(self, obs: Observation) -> Sensed:
        """B = N, every state fresh: each robot's slots hold the other robots within the filter's
        sensing radius, by increasing index (what the simulator's safety filter sees)."""
        assert self.safety is not None
        return Sensed.nearby(obs.q, obs.q[:, :2], self.safety.sensing_radius_m, np.arange(self.size))

    def inputs(self, obs: Observation, nbrs: Neighbours) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """(v, omega) from the law and after the limits, without moving the robots (continuous mode)."""
        x = LawInputs(
            obs.t,
            self.indices,
            obs.q,
            obs.e,
            obs.theta_e,
            obs.p_d,
            obs.theta_d,
            obs.v_d,
            obs.omega_d,
            None,
            None,
            nbrs,
            self.gains_for(nbrs),
            self._no_extras,
            self.limits,
        )
        v, omega = self.bound.impl(x)
        v_app, w_app = self.limits.apply(v, omega)
        return v, omega, v_app, w_app

    def all_visible(self, obs: Observation, adjacency: BoolArray) -> Neighbours:
        """B = N with every state visible: robot i's slots are all N robots, those off the graph empty."""
        n = self.size
        index = np.where(adjacency, np.arange(n)[None, :], -1)
        return Neighbours(index, np.broadcast_to(obs.e, (n, n, 2)), np.broadcast_to(obs.theta_e, (n, n)))


@dataclass(frozen=True)
class _Filtered:
    v: FloatArray
    omega: FloatArray
    outcome: SafetyOutcome


def in_range_of(
    own_xy: FloatArray, peer_xy: FloatArray, was_edge: BoolArray, radius_m: float, hysteresis_m: float
) -> BoolArray:
    """The range rule with hysteresis between each robot (B, 2) and its candidates (B, K, 2).

    The same arithmetic as swarm.core.graph.distances (p_i - p_j, then the norm), so both ends of
    a pair and the simulator decide every edge from the very same number.
    """
    d = np.linalg.norm(own_xy[:, None, :] - peer_xy, axis=-1)
    return in_range(d, was_edge, radius_m, hysteresis_m)


__all__ = [
    "Commands",
    "FormationCore",
    "IntArray",
    "LawFailure",
    "Neighbours",
    "Observation",
    "SafetyOutcome",
    "Sensed",
    "SpeedStage",
    "in_range_of",
]
