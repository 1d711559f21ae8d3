"""What a node knows of the other robots, and which of them each of its robots couples with.

Lockstep: both ends decide an edge from the same pair of tick-k positions and the same history,
with the simulator's range rule and arithmetic (swarm.core.step.in_range_of), so edges are
symmetric at every tick and equal the simulator's. Realtime: an edge counts only when each end
lists the other among its range candidates (mutual), and only with fresh data.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from swarm.core.step import Neighbours, in_range_of
from swarm.runtime.messages import AgentState

#: A peer whose latest state is this many max-ages old is forgotten (its next state brings it back).
FORGET_AFTER = 8
HISTORY = 8
#: Largest sequence step accepted from a known peer (a node's seq grows by B robots per tick).
MAX_SEQ_STEP = 1_000_000


@dataclass
class Peer:
    history: deque[AgentState] = field(default_factory=lambda: deque(maxlen=HISTORY))
    last_seq: int = -1

    @property
    def latest(self) -> AgentState | None:
        return self.history[-1] if self.history else None

    def at_tick(self, k: int) -> AgentState | None:
        for s in reversed(self.history):
            if s.tick == k:
                return s
        return None

    def at_stage(self, k: int, stage: int) -> AgentState | None:
        """Its tick-k state of the given exchange or a later one (stage 1 repeats stage 0's fields)."""
        for s in reversed(self.history):
            if s.tick == k and s.stage >= stage:
                return s
        return None

    def before(self, k: int) -> AgentState | None:
        return next((s for s in reversed(self.history) if s.tick < k), None)


class PeerTable:
    """Latest states (a few ticks of history) and liveliness of every robot a node hears."""

    def __init__(self) -> None:
        self.peers: dict[int, Peer] = {}
        self.alive: set[int] = set()
        self.departed: set[int] = set()  # tokens seen going (and not back)

    def accept(self, s: AgentState) -> str | None:
        """File a decoded state; returns a drop reason, "repeat" for a harmless repeat, or None."""
        peer = self.peers.setdefault(s.agent, Peer())
        latest = peer.latest
        if s.seq == peer.last_seq and latest is not None and latest.tick == s.tick:
            return "repeat"  # a cell crossing puts the same state on both cells
        if s.seq <= peer.last_seq:
            return "stale"
        if peer.last_seq >= 0 and s.seq > peer.last_seq + MAX_SEQ_STEP:
            return "seq_jump"  # a restarted sender comes back with a new liveliness epoch (left, then joined)
        peer.last_seq = s.seq
        peer.history.append(s)
        return None

    def joined(self, j: int) -> None:
        self.alive.add(j)
        self.departed.discard(j)

    def left(self, j: int) -> None:
        self.alive.discard(j)
        self.departed.add(j)
        self.peers.pop(j, None)

    def live_by_roster(self, ids: Iterable[int]) -> None:
        """Lockstep: the supervisor's live agents count as live here too, unless this node saw their
        token go (their token may reach this node after the run started: waiting for them at tick 0
        is what makes the barrier exact)."""
        for j in ids:
            if j not in self.departed:
                self.alive.add(j)

    def at_tick(self, j: int, k: int) -> AgentState | None:
        peer = self.peers.get(j)
        return peer.at_tick(k) if peer is not None else None

    def at_stage(self, j: int, k: int, stage: int) -> AgentState | None:
        peer = self.peers.get(j)
        return peer.at_stage(k, stage) if peer is not None else None

    def fresh(self, t: float, max_age_s: float) -> dict[int, AgentState]:
        """Live peers' latest states at most max_age_s old at mission time t; long-silent peers forgotten."""
        out: dict[int, AgentState] = {}
        for j in list(self.peers):
            s = self.peers[j].latest
            if s is None or j not in self.alive or s.tick < 0:
                continue
            if t - s.t <= max_age_s:
                out[j] = s
            elif t - s.t > FORGET_AFTER * max_age_s:
                del self.peers[j]
        return out

    def forget_silent(self, k: int, ticks: int = 2) -> None:
        """Lockstep, partitioned keys: drop peers not heard for `ticks` ticks (they left our cells)."""
        for j in [j for j, p in self.peers.items() if p.latest is not None and p.latest.tick < k - ticks]:
            del self.peers[j]


def in_range(
    own_xy: tuple[float, float], states: dict[int, AgentState], previous: Iterable[int], radius_m: float, hyst_m: float
) -> set[int]:
    """The peers within range of one robot, with hysteresis on its previous set."""
    if not states:
        return set()
    prev = set(previous)
    ids = sorted(states)
    xy = np.array([[states[j].x, states[j].y] for j in ids])[None]
    was = np.array([[j in prev for j in ids]])
    keep = in_range_of(np.array([own_xy]), xy, was, radius_m, hyst_m)[0]
    return {j for j, k in zip(ids, keep, strict=True) if k}


def mutual_candidates(own: int, candidates: Iterable[int], fresh: dict[int, AgentState]) -> set[int]:
    """Candidates that list `own` back in their latest published candidates."""
    return {j for j in candidates if j in fresh and own in fresh[j].candidates}


@dataclass(frozen=True)
class Heard:
    """The fresh peers' latest states as arrays (K peers), for choosing every robot's neighbours at once."""

    ids: NDArray[np.int64]  # (K,) robot ids
    xy: NDArray[np.float64]  # (K, 2)
    e: NDArray[np.float64]  # (K, 2)
    theta_e: NDArray[np.float64]  # (K,)
    t: NDArray[np.float64]  # (K,)
    lists: NDArray[np.bool_]  # (K, N + 1): lists[k, i] = peer k lists robot i among its candidates
    theta: NDArray[np.float64]  # (K,): the senders' headings (the Chapter 3 laws rotate e_j by them)
    # With rates=True (the laws that need them, swarm/core/step.py): the senders' robot-frame error
    # rates (K, 3) and world-frame error rates e_j' (K, 2), zero where a sender sent none.
    error_rate: NDArray[np.float64] | None = None
    e_rate: NDArray[np.float64] | None = None

    @staticmethod
    def of(fresh: dict[int, AgentState], n: int, rates: bool = False) -> Heard:
        states = [fresh[j] for j in sorted(fresh)]
        rows = np.array([(s.x, s.y, s.e_x, s.e_y, s.theta_e, s.t, s.theta) for s in states], dtype=float)
        rows = rows.reshape(-1, 7)
        lists = np.zeros((len(states), n + 1), dtype=bool)
        for k, s in enumerate(states):
            c = [i for i in s.candidates if 0 < i <= n]
            lists[k, c] = True
        ids = np.array([s.agent for s in states], dtype=np.int64)
        error_rate = e_rate = None
        if rates:
            error_rate = np.array([padded(s.error_rate, 3) for s in states], dtype=float).reshape(-1, 3)
            e_rate = np.array([padded(s.e_rate, 2) for s in states], dtype=float).reshape(-1, 2)
        return Heard(ids, rows[:, 0:2], rows[:, 2:4], rows[:, 4], rows[:, 5], lists, rows[:, 6], error_rate, e_rate)


def padded(values: list[float], width: int) -> list[float]:
    """A rate field as sent, or zeros if the sender sent none (an older sender, or another law)."""
    return values if len(values) == width else [0.0] * width


def realtime_choice(
    own: NDArray[np.int64],
    own_xy: NDArray[np.float64],
    heard: Heard,
    was: NDArray[np.bool_],
    may: NDArray[np.bool_],
    radius_m: float | None,
    hyst_m: float,
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """(candidates, chosen), each (B, K), for B robots (ids `own`) and K heard peers.

    Range graph (radius_m set): candidates by the range rule with hysteresis on `was` (B, N + 1,
    the previous candidates by id); chosen = candidates that list the robot back (mutual).
    Fixed graph: candidates = chosen = the heard peers each robot may couple with (`may`, B x N + 1).
    """
    others = heard.ids[None, :] != own[:, None]
    if radius_m is None:
        chosen = may[:, heard.ids] & others
        return chosen, chosen
    cand = (
        in_range_of(own_xy, np.broadcast_to(heard.xy, (own.size, *heard.xy.shape)), was[:, heard.ids], radius_m, hyst_m)
        & others
    )
    return cand, cand & heard.lists[:, own].T


def slots(chosen: NDArray[np.bool_], heard: Heard) -> tuple[Neighbours, list[list[int]]]:
    """The chosen peers as compact neighbour slots (ids in increasing order) and as id lists."""
    kmax = int(chosen.sum(axis=1).max(initial=0))
    order = np.argsort(~chosen, axis=1, kind="stable")[:, :kmax]
    used = np.take_along_axis(chosen, order, axis=1)
    index = np.where(used, heard.ids[order] - 1, -1)
    error_rate = None if heard.error_rate is None else heard.error_rate[order] * used[..., None]
    e_rate = None if heard.e_rate is None else heard.e_rate[order] * used[..., None]
    nbrs = Neighbours(
        index,
        heard.e[order] * used[..., None],
        heard.theta_e[order] * used,
        heard.theta[order] * used,
        error_rate,
        e_rate,
    )
    return nbrs, [[int(j) + 1 for j in row[row >= 0]] for row in index]
