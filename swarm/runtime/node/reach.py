"""Lockstep with partitioned keys: whose tick-k state a robot must wait for.

Flat keys: every live robot it may couple with. Partitioned keys: those it may be in range of at
tick k, judged from their states of the last two ticks (each robot moves at most v_max * dt per
tick, plus a perturbation's jump); robots in cells it only just subscribed to are more than
cell_m - v_max * dt away, hence out of reach (docs/runtime.md, "Range-partitioned key space").
"""

from __future__ import annotations

import math

import numpy as np

from swarm.runtime.node.cells import cell_of, cells_around
from swarm.runtime.node.peers import PeerTable
from swarm.runtime.protocol.formation import FormationView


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


def required_in_cells(
    ids: list[int], k: int, xy: np.ndarray, jumps: dict[int, float], view: FormationView, peers: PeerTable
) -> list[set[int]]:
    """lockstep_required for B robots (ids, positions xy (B, 2)) at once, partitioned keys: the same
    sets, from the same arithmetic per pair (the rule's Python loop over B x K pairs was most of a
    1000-robot lockstep tick)."""
    rg, sensing = view.range, view.safety
    assert rg is not None and rg.cell_m is not None
    alive = peers.alive
    if k > 2:
        heard = [j for j in peers.peers if j in alive]
    else:
        heard = [j for j in range(1, view.size + 1) if j in alive]
    if not heard:
        return [set() for _ in ids]
    radius = rg.radius_m + rg.hysteresis_m
    if sensing is not None:
        radius = max(radius, sensing.sensing_radius_m)
    has_k, known, at, unheard = [], [], [], []
    for j in heard:
        peer = peers.peers.get(j)
        s = None if peer is None else peer.at_tick(k)
        has_k.append(s is not None)
        s = s if s is not None else (peer.before(k) if peer is not None else None)
        unheard.append(s is None)
        if s is not None:
            known.append((s.x, s.y))
            at.append(s.tick)
        else:  # not heard yet (its hello may predate our subscriptions): its scenario start
            x0, y0, _ = view.scenario.robots[j - 1].initial
            known.append((x0, y0))
            at.append(-1)
    j_ids = np.array(heard, dtype=np.int64)
    own = np.array(ids, dtype=np.int64)
    kxy, at_j = np.array(known, dtype=float), np.array(at, dtype=np.int64)
    may = j_ids[None, :] != own[:, None]
    if sensing is None:  # only robots it may couple with
        adj = view.gains.adjacency
        if adj is not None:
            may &= adj[own[:, None] - 1, j_ids[None, :] - 1].astype(bool)
    # a peer last heard before tick k, in a cell around the robot's, within reach since then
    # (x and y apart: .all over a last axis of 2 is ten times slower at B x J of 125 x 400)
    heard_cells = np.floor(kxy / rg.cell_m)
    own_cells = np.floor(xy / rg.cell_m)
    near_x = np.abs(heard_cells[None, :, 0] - own_cells[:, None, 0]) <= 1
    near_cell = near_x & (np.abs(heard_cells[None, :, 1] - own_cells[:, None, 1]) <= 1) | np.array(unheard)
    reach: np.ndarray = (radius + 2 * view.limits.v_max_m_s * view.period_s * (k - at_j))[None, :]
    if jumps:
        jump_j = np.array([jumps.get(int(j), 0.0) for j in j_ids])
        jump_i = np.array([jumps.get(i, 0.0) for i in ids])
        reach = reach + (jump_j[None, :] + jump_i[:, None])
    # Squared distances (np.hypot is ~10x slower); they and math.hypot may differ in the last bits:
    # a hair more reach waits for a superset.
    dx, dy = kxy[None, :, 0] - xy[:, None, 0], kxy[None, :, 1] - xy[:, None, 1]
    limit = reach * (1 + 1e-12)
    within = near_cell & (at_j >= k - 2)[None, :] & (dx * dx + dy * dy <= limit * limit)
    need = may & (np.array(has_k)[None, :] | within)
    return [set(j_ids[row].tolist()) for row in need]
