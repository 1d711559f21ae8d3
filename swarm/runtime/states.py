"""The state message a robot publishes each tick: its pose and errors at t_k, its last input, its health."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from swarm.core.step import Observation
from swarm.runtime.messages import AgentState

if TYPE_CHECKING:
    from swarm.runtime.robots import Robots


def robot_state(
    r: Robots,
    b: int,
    agent: int,
    k: int,
    t: float,
    obs: Observation,
    figures: tuple[float, float, float, float],
    sent_at: float,
    dropped: dict[str, int],
    cell: tuple[int, int] | None,
) -> AgentState:
    """Robot b's (id `agent`) AgentState at tick k; `figures` = (latency p50, p99, rx rate, age p99)."""
    q, e = obs.q[b], obs.e[b]
    p50, p99, rate, age99 = figures
    return AgentState(
        agent=agent,
        seq=r.seq,
        tick=k,
        t=t,
        x=float(q[0]),
        y=float(q[1]),
        theta=float(q[2]),
        e_x=float(e[0]),
        e_y=float(e[1]),
        theta_e=float(obs.theta_e[b]),
        v=float(r.last_v[b]),
        omega=float(r.last_w[b]),
        input_tick=r.last_tick,
        neighbours=r.last_nbrs[b],
        candidates=sorted(r.candidates[b]),
        ref_revision=r.view.revision,
        loop_period_s=r.health.loop_period_s,
        deadline_misses=r.misses(),
        nbr_age_max_s=float(r.nbr_age_max[b]),
        dropped=dropped,
        mode=r.view.mode,
        rx_latency_p50_s=p50,
        rx_latency_p99_s=p99,
        rx_rate_hz=rate,
        nbr_age_p99_s=age99,
        degree_exceeded=r.health.degree_exceeded,
        sent_at=sent_at,
        cell=list(cell) if cell is not None else None,
        **_beyond_chapter_4(r, b, obs),
    )


def _beyond_chapter_4(r: Robots, b: int, obs: Observation) -> dict[str, Any]:
    """The fields the Chapter 3 and 5 laws, car-likes and the safety filter fill (swarm/core/step.py);
    the Chapter 4 laws on unicycles leave them at their defaults (still encoded: 369 -> 450 B for a default state)."""
    out: dict[str, Any] = {}
    if obs.state is not None and obs.state.shape[1] > 3:
        out["extra"] = obs.state[b, 3:].tolist()
    if obs.error_rate is not None:
        out["error_rate"] = obs.error_rate[b].tolist()
    if r.e_rate is not None:
        out["e_rate"] = r.e_rate[b].tolist()
    if r.last_applied[b]:
        out["input_applied"] = r.last_applied[b]
    if r.last_safety is not None:
        out["safety_active"] = bool(r.last_safety[0][b])
        out["safety_feasible"] = bool(r.last_safety[1][b])
    return out
