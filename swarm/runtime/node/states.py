"""The state messages a node's robots publish each tick: pose and errors at t_k, last input, health.

tick_states reads two small values, not the node: what the robots' last act did (LastAct, kept by
swarm/runtime/node/fleet.py) and what every state of the tick shares (StateHeader, made by
swarm/runtime/node/outlet.py).
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass, field
from typing import Any

import msgspec
import numpy as np

from swarm.core.geometry import FloatArray
from swarm.core.step import Observation
from swarm.runtime.protocol.messages import AgentState


def _zeros(b: int) -> FloatArray:
    return np.zeros(b)


@dataclass
class LastAct:
    """What a node's B robots did at their last tick (row b: robot ids[b]), as their next states say."""

    ids: list[int]
    tick: int = -1  # the tick of the last input (AgentState.input_tick)
    v: FloatArray = field(init=False)  # the law's (v, omega)
    omega: FloatArray = field(init=False)
    u: tuple[FloatArray, FloatArray] = field(init=False)  # what the plants took
    applied: list[list[float]] = field(init=False)  # AgentState.input_applied of each robot
    safety: tuple[np.ndarray, np.ndarray] | None = None  # (active, feasible) of the last input
    e_rate: FloatArray | None = None  # (B, 2) e_i' of the tick (formations with car-likes)
    neighbours: list[list[int]] = field(init=False)
    candidates: list[Collection[int]] = field(init=False)  # each robot's range candidates
    nbr_age_max: FloatArray = field(init=False)
    halted: bool = False
    law_failed: list[str] | None = None  # per robot, why its law failed ("" while it runs; swarm/runtime/node/fleet.py)

    def __post_init__(self) -> None:
        b = len(self.ids)
        self.v, self.omega, self.nbr_age_max = _zeros(b), _zeros(b), _zeros(b)
        self.u = (_zeros(b), _zeros(b))
        self.applied = [[] for _ in self.ids]
        self.neighbours = [[] for _ in self.ids]
        self.candidates = [set() for _ in self.ids]


@dataclass(frozen=True)
class StateHeader:
    """What every robot's state of one tick shares; robot b's seq is seq + b + 1."""

    seq: int
    revision: int
    mode: str
    loop_period_s: float
    deadline_misses: int
    dropped: dict[str, int]
    degree_exceeded: int
    figures: tuple[float, float, float, float]  # (latency p50, p99, rx rate, age p99)
    sent_at: float


def tick_states(
    h: StateHeader,
    last: LastAct,
    k: int,
    t: float,
    obs: Observation,
    cells: list[tuple[int, int]] | None,
    stage: int = 0,
) -> list[AgentState]:
    """Every robot's AgentState at tick k. What all robots share is filled in once, the arrays are
    turned into Python floats in bulk (swarm/runtime/node/outlet.py publishes them)."""
    p50, p99, rate, age99 = h.figures
    shared = AgentState(
        agent=0,
        seq=0,
        tick=k,
        t=t,
        x=0.0,
        y=0.0,
        theta=0.0,
        e_x=0.0,
        e_y=0.0,
        theta_e=0.0,
        input_tick=last.tick,
        ref_revision=h.revision,
        loop_period_s=h.loop_period_s,
        deadline_misses=h.deadline_misses,
        dropped=h.dropped,
        mode=h.mode,
        rx_latency_p50_s=p50,
        rx_latency_p99_s=p99,
        rx_rate_hz=rate,
        nbr_age_p99_s=age99,
        degree_exceeded=h.degree_exceeded,
        sent_at=h.sent_at,
        stage=stage,
    )
    q, e, theta_e = obs.q.tolist(), obs.e.tolist(), obs.theta_e.tolist()
    v, w, age = last.v.tolist(), last.omega.tolist(), last.nbr_age_max.tolist()
    extras = _beyond_chapter_4(last, obs)
    replace = msgspec.structs.replace
    out = []
    for b, i in enumerate(last.ids):
        (x, y, th), (ex, ey) = q[b], e[b]
        out.append(
            replace(
                shared,
                agent=i,
                seq=h.seq + b + 1,
                x=x,
                y=y,
                theta=th,
                e_x=ex,
                e_y=ey,
                theta_e=theta_e[b],
                v=v[b],
                omega=w[b],
                neighbours=last.neighbours[b],
                candidates=sorted(last.candidates[b]),
                nbr_age_max_s=age[b],
                cell=list(cells[b]) if cells is not None else None,
                **extras[b],
            )
        )
    return out


def _beyond_chapter_4(last: LastAct, obs: Observation) -> list[dict[str, Any]]:
    """Per robot, the fields the Chapter 3 and 5 laws, car-likes and the safety filter fill
    (swarm/core/step.py); the Chapter 4 laws on unicycles leave them at their defaults, which
    the encoder leaves out (AgentState is omit_defaults)."""
    out: list[dict[str, Any]] = [{} for _ in last.ids]
    if obs.state is not None and obs.state.shape[1] > 3:
        for d, row in zip(out, obs.state[:, 3:].tolist(), strict=True):
            d["extra"] = row
    if obs.error_rate is not None:
        for d, row in zip(out, obs.error_rate.tolist(), strict=True):
            d["error_rate"] = row
    if last.law_failed is not None:
        for d, why in zip(out, last.law_failed, strict=True):
            if why:
                d["law_failed"] = why
    if last.e_rate is not None:
        for d, row in zip(out, last.e_rate.tolist(), strict=True):
            d["e_rate"] = row
    for d, applied in zip(out, last.applied, strict=True):
        if applied:
            d["input_applied"] = applied
    if last.safety is not None:
        for d, a, f in zip(out, last.safety[0].tolist(), last.safety[1].tolist(), strict=True):
            d["safety_active"], d["safety_feasible"] = bool(a), bool(f)
    return out
