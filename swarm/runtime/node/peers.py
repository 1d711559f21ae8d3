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
from itertools import chain
from typing import Any

import numpy as np
from numpy.typing import NDArray

from swarm.core.step import Neighbours, in_range_of
from swarm.runtime.protocol.admission import Sequences, range_problem
from swarm.runtime.protocol.messages import AgentState

#: A peer whose latest state is this many max-ages old is forgotten (its next state brings it back).
FORGET_AFTER = 8
HISTORY = 8


@dataclass
class Peer:
    history: deque[AgentState] = field(default_factory=lambda: deque(maxlen=HISTORY))

    @property
    def latest(self) -> AgentState | None:
        return self.history[-1] if self.history else None

    def at_tick(self, k: int) -> AgentState | None:
        """Its tick-k state. The history is in sequence order, so in tick order: the scan stops at
        the first older tick (a peer not yet at tick k costs one look, the lockstep barrier's case)."""
        for s in reversed(self.history):
            if s.tick == k:
                return s
            if s.tick < k:
                return None
        return None

    def at_stage(self, k: int, stage: int) -> AgentState | None:
        """Its tick-k state of the given exchange or a later one (stage 1 repeats stage 0's fields)."""
        for s in reversed(self.history):
            if s.tick == k and s.stage >= stage:
                return s
        return None

    def before(self, k: int) -> AgentState | None:
        for s in reversed(self.history):
            if s.tick < k:
                return s
        return None


class PeerTable:
    """Latest states (a few ticks of history) and liveliness of every robot a node hears, and the
    sequence of each (swarm/runtime/protocol/admission.py: Sequences; a forgotten peer's next state
    is a new baseline)."""

    def __init__(self) -> None:
        self.peers: dict[int, Peer] = {}
        self.alive: set[int] = set()
        self.departed: set[int] = set()  # tokens seen going (and not back)
        self.sequences = Sequences()

    def accept(self, s: AgentState) -> str | None:
        """File a state past the window check: the sequence (a restarted sender comes back with a new
        liveliness epoch: left, then joined), then the ranges; returns a drop reason, "repeat" for
        a harmless repeat, or None."""
        peer = self.peers.get(s.agent)
        if peer is None:
            peer = self.peers[s.agent] = Peer()
        problem = self.sequences.problem(s.agent, s.seq) or range_problem(s)
        if problem == "duplicate":  # a cell crossing puts the same state on both cells
            latest = peer.history[-1] if peer.history else None
            return "repeat" if latest is not None and latest.tick == s.tick else "stale"
        if problem is not None:
            return problem
        self.sequences.last[s.agent] = s.seq
        peer.history.append(s)
        return None

    def _forget(self, j: int) -> None:
        self.peers.pop(j, None)
        self.sequences.epoch(j)

    def joined(self, j: int) -> None:
        self.alive.add(j)
        self.departed.discard(j)

    def left(self, j: int) -> None:
        self.alive.discard(j)
        self.departed.add(j)
        self._forget(j)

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
                self._forget(j)
        return out

    def forget_silent(self, k: int, ticks: int = 2) -> None:
        """Lockstep, partitioned keys: drop peers not heard for `ticks` ticks (they left our cells)."""
        for j in [j for j, p in self.peers.items() if p.latest is not None and p.latest.tick < k - ticks]:
            self._forget(j)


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
        lens = [len(s.candidates) for s in states]
        if sum(lens):
            row = np.repeat(np.arange(len(states)), lens)
            # as floats: a hostile sender's ids may not fit in int64 (they fail the range test)
            col = np.fromiter(chain.from_iterable(s.candidates for s in states), dtype=float, count=sum(lens))
            ok = (col > 0) & (col <= n)
            lists[row[ok], col[ok].astype(np.int64)] = True
        ids = np.array([s.agent for s in states], dtype=np.int64)
        error_rate = e_rate = None
        if rates:
            error_rate = np.array([padded(s.error_rate, 3) for s in states], dtype=float).reshape(-1, 3)
            e_rate = np.array([padded(s.e_rate, 2) for s in states], dtype=float).reshape(-1, 2)
        return Heard(ids, rows[:, 0:2], rows[:, 2:4], rows[:, 4], rows[:, 5], lists, rows[:, 6], error_rate, e_rate)


def padded(values: list[float], width: int) -> list[float]:
    """A rate field as sent, or zeros if the sender sent none (an older sender, or another law)."""
    return values if len(values) == width else [0.0] * width


#: Below this many robot x peer pairs every pair is tested; above, a k-d tree finds those in range.
DENSE_PAIRS = 4096


@dataclass(frozen=True)
class Pairs:
    """Robot-peer pairs of a node's realtime tick: robot b (row of the node) with heard peer k
    (index into Heard), sorted by (b, k), so each robot's peers come by increasing id."""

    b: NDArray[np.int64]
    k: NDArray[np.int64]

    @staticmethod
    def empty() -> Pairs:
        return Pairs(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))

    def keep(self, mask: NDArray[np.bool_]) -> Pairs:
        return Pairs(self.b[mask], self.k[mask])

    def per_robot(self, values: NDArray[Any], robots: int) -> list[list[Any]]:
        """values (one per pair) split into each robot's list."""
        ends = np.searchsorted(self.b, np.arange(1, robots + 1)).tolist()
        flat = values.tolist()
        return [flat[a:z] for a, z in zip([0, *ends[:-1]], ends, strict=True)]


def realtime_choice(
    own: NDArray[np.int64],
    own_xy: NDArray[np.float64],
    heard: Heard,
    was: NDArray[np.bool_],
    may: NDArray[np.bool_],
    radius_m: float | None,
    hyst_m: float,
) -> tuple[Pairs, Pairs]:
    """(candidates, chosen) of B robots (ids `own`) among K heard peers, as pairs.

    Range graph (radius_m set): candidates by the range rule with hysteresis on `was` (B, N + 1,
    the previous candidates by id); chosen = candidates that list the robot back (mutual). Every
    pair's distance is swarm.core.step.in_range_of's arithmetic on that pair alone; a k-d tree
    only narrows which pairs are tested (those within R + h, with a margin). Fixed graph:
    candidates = chosen = the heard peers each robot may couple with (`may`, B x N + 1).
    """
    if radius_m is None:
        b, k = np.nonzero(may[:, heard.ids] & (heard.ids[None, :] != own[:, None]))
        chosen = Pairs(b, k)
        return chosen, chosen
    near = _near_pairs(own_xy, heard.xy, radius_m + hyst_m)
    near = near.keep(heard.ids[near.k] != own[near.b])
    at = (own_xy[near.b], heard.xy[near.k][:, None], was[near.b, heard.ids[near.k]][:, None])  # each pair a 1 x 1 block
    ok = in_range_of(*at, radius_m, hyst_m)
    cand = near.keep(ok[:, 0])
    return cand, cand.keep(heard.lists[cand.k, own[cand.b]])


def _near_pairs(own_xy: NDArray[np.float64], xy: NDArray[np.float64], reach_m: float) -> Pairs:
    """Every (robot, peer) pair closer than reach_m (and some a little farther), sorted by (b, k)."""
    if own_xy.shape[0] * xy.shape[0] <= DENSE_PAIRS:
        b, k = np.nonzero(np.ones((own_xy.shape[0], xy.shape[0]), dtype=bool))
        return Pairs(b, k)
    from scipy.spatial import cKDTree  # only for large nodes: every agent process would pay its import

    found = cKDTree(own_xy).sparse_distance_matrix(cKDTree(xy), reach_m * (1 + 1e-9) + 1e-12, output_type="ndarray")
    b, k = found["i"].astype(np.int64), found["j"].astype(np.int64)
    order = np.lexsort((k, b))
    return Pairs(b[order], k[order])


def slots(chosen: Pairs, robots: int, heard: Heard) -> tuple[Neighbours, list[list[int]]]:
    """The chosen peers as compact neighbour slots (ids in increasing order) and as id lists."""
    counts = np.bincount(chosen.b, minlength=robots)
    kmax = int(counts.max(initial=0))
    pos = np.arange(chosen.b.size) - (np.cumsum(counts) - counts)[chosen.b]
    at = (chosen.b, pos)
    index = np.full((robots, kmax), -1, dtype=np.int64)
    index[at] = heard.ids[chosen.k] - 1

    def fill(values: NDArray[np.float64] | None) -> NDArray[np.float64] | None:
        if values is None:
            return None
        out = np.zeros((robots, kmax, *values.shape[1:]))
        out[at] = values[chosen.k]
        return out

    e, theta_e, theta = fill(heard.e), fill(heard.theta_e), fill(heard.theta)
    assert e is not None and theta_e is not None
    nbrs = Neighbours(index, e, theta_e, theta, fill(heard.error_rate), fill(heard.e_rate))
    return nbrs, chosen.per_robot(heard.ids[chosen.k], robots)
