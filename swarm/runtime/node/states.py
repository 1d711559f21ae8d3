"""The state messages a node's robots publish each tick: pose and errors at t_k, last input, health."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import msgspec

from swarm.core.step import Observation
from swarm.runtime.protocol.messages import AgentState

if TYPE_CHECKING:
    from swarm.runtime.node.robots import Robots


def tick_states(
    r: Robots,
    k: int,
    t: float,
    obs: Observation,
    figures: tuple[float, float, float, float],
    sent_at: float,
    cells: list[tuple[int, int]] | None,
    stage: int = 0,
) -> list[AgentState]:
    """Every robot's AgentState at tick k (robot b has id r.ids[b] and sequence number r.seq + b + 1);
    `figures` = (latency p50, p99, rx rate, age p99). What all robots share is filled in once, the
    arrays are turned into Python floats in bulk (swarm/runtime/node/robots.py publishes them)."""
    p50, p99, rate, age99 = figures
    h = r.health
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
        input_tick=r.last_tick,
        ref_revision=r.view.revision,
        loop_period_s=h.loop_period_s,
        deadline_misses=r.misses(),
        dropped=dict(r.inbound.dropped),
        mode=r.view.mode,
        rx_latency_p50_s=p50,
        rx_latency_p99_s=p99,
        rx_rate_hz=rate,
        nbr_age_p99_s=age99,
        degree_exceeded=h.degree_exceeded,
        sent_at=sent_at,
        stage=stage,
    )
    q, e, theta_e = obs.q.tolist(), obs.e.tolist(), obs.theta_e.tolist()
    v, w, age = r.last_v.tolist(), r.last_w.tolist(), r.nbr_age_max.tolist()
    extras = _beyond_chapter_4(r, obs)
    replace = msgspec.structs.replace
    out = []
    for b, i in enumerate(r.ids):
        (x, y, th), (ex, ey) = q[b], e[b]
        out.append(
            replace(
                shared,
                agent=i,
                seq=r.seq + b + 1,
                x=x,
                y=y,
                theta=th,
                e_x=ex,
                e_y=ey,
                theta_e=theta_e[b],
                v=v[b],
                omega=w[b],
                neighbours=r.last_nbrs[b],
                candidates=sorted(r.candidates[b]),
                nbr_age_max_s=age[b],
                cell=list(cells[b]) if cells is not None else None,
                **extras[b],
            )
        )
    return out


def _beyond_chapter_4(r: Robots, obs: Observation) -> list[dict[str, Any]]:
    """Per robot, the fields the Chapter 3 and 5 laws, car-likes and the safety filter fill
    (swarm/core/step.py); the Chapter 4 laws on unicycles leave them at their defaults, which
    the encoder leaves out (AgentState is omit_defaults)."""
    out: list[dict[str, Any]] = [{} for _ in r.ids]
    if obs.state is not None and obs.state.shape[1] > 3:
        for d, row in zip(out, obs.state[:, 3:].tolist(), strict=True):
            d["extra"] = row
    if obs.error_rate is not None:
        for d, row in zip(out, obs.error_rate.tolist(), strict=True):
            d["error_rate"] = row
    if r.e_rate is not None:
        for d, row in zip(out, r.e_rate.tolist(), strict=True):
            d["e_rate"] = row
    for d, applied in zip(out, r.last_applied, strict=True):
        if applied:
            d["input_applied"] = applied
    if r.last_safety is not None:
        for d, a, f in zip(out, r.last_safety[0].tolist(), r.last_safety[1].tolist(), strict=True):
            d["safety_active"], d["safety_feasible"] = bool(a), bool(f)
    return out
