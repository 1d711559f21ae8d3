"""Lockstep with partitioned keys: whose tick-k state a robot must wait for.

Flat keys: every live robot it may couple with. Partitioned keys: those it may be in range of at
tick k, judged from their states of the last two ticks (each robot moves at most v_max * dt per
tick, plus a perturbation's jump); robots in cells it only just subscribed to are more than
cell_m - v_max * dt away, hence out of reach (docs/runtime.md, "Range-partitioned key space").
"""

from __future__ import annotations

import math

from swarm.runtime.cells import cell_of, cells_around
from swarm.runtime.formation import FormationView
from swarm.runtime.peers import PeerTable


def lockstep_required(
    i: int, k: int, xy: tuple[float, float], jumps: dict[int, float], view: FormationView, peers: PeerTable
) -> set[int]:
    """With the [safety] filter also every robot that may be within its sensing radius (coupled
    or not): the filter of tick k sees their tick-k positions, as in the simulator."""
    rg, sensing = view.range, view.safety
    if rg is None or rg.cell_m is None:
        if sensing is not None:
            return peers.alive - {i}
        return set(view.potential(i) & peers.alive)
    if sensing is not None:
        need = {j for j in (peers.peers if k > 2 else range(1, view.size + 1)) if j in peers.alive and j != i}
    elif k > 2:  # only robots heard in our cells lately (a few), not the whole formation
        need = {j for j in peers.peers if j in peers.alive and view.may_couple(i, j)}
    else:
        need = set(view.potential(i) & peers.alive)
    radius = rg.radius_m + rg.hysteresis_m
    if sensing is not None:
        radius = max(radius, sensing.sensing_radius_m)
    mine = cells_around(cell_of(xy, rg.cell_m))
    out = set()
    for j in need:
        peer = peers.peers.get(j)
        if peer is not None and peer.at_tick(k) is not None:
            out.add(j)
            continue
        s = peer.before(k) if peer is not None else None
        if s is not None:
            known, at = (s.x, s.y), s.tick
            if cell_of(known, rg.cell_m) not in mine:
                continue
        else:  # not heard yet (its hello may predate our subscriptions): its scenario start
            x0, y0, _ = view.scenario.robots[j - 1].initial
            known, at = (x0, y0), -1
        if at < k - 2:
            continue
        reach = radius + 2 * view.limits.v_max_m_s * view.period_s * (k - at)
        reach += jumps.get(j, 0.0) + jumps.get(i, 0.0)
        if math.hypot(known[0] - xy[0], known[1] - xy[1]) <= reach:
            out.add(j)
    return out
