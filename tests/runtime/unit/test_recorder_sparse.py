"""The recorder's sparse neighbour listings against the dense (ticks, N, N) form they replace.

A random run on a switching range graph (robots drift, so edges come and go), with one-sided
listings, ids outside 1..N (0, negative, N + 1, past int64), repeated ids, self-listings, states
that overwrite an earlier one of the same tick (also after the tick was folded or completed), late
states and missing ones. The dense form is computed here from the states fed in, as the recorder
did before: listed[k, i, j] = i listed j at input tick k, a later state's list replacing the row.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarm.core.graph import SparseAdjacency, edge_key_events, mutual, mutual_pairs, pair_events
from swarm.core.metrics import LARGE_N, edge_counts
from swarm.results import summarise
from swarm.runtime.protocol.messages import AgentState
from swarm.runtime.recording import listings as listings_module
from swarm.runtime.recording.listings import fold_listing
from swarm.runtime.recording.recorder import Recorder
from swarm.scenario.demo import lattice_demo

PERIOD = 0.05
ODD_IDS = [0, -1, -(2**40), 2**63, 2**64 - 1, 10**6]


class Dense:
    """The recorder's former listing: a (ticks, N, N) bool array and the functions it fed."""

    def __init__(self, n: int, steps: int) -> None:
        self.n, self.steps = n, steps
        self.listed = np.zeros((steps, n, n), dtype=bool)
        self.has_input = np.zeros((steps, n), dtype=bool)
        self.cells: dict[tuple[int, int], tuple[int, int]] = {}
        self.completed = -1
        self.edges: set[tuple[int, int]] | None = None

    def add(self, s: AgentState) -> None:
        i, k = s.agent - 1, s.input_tick
        if 0 <= s.tick < self.steps and s.cell is not None:
            self.cells[(s.tick, i)] = (s.cell[0], s.cell[1])
        if 0 <= k < self.steps:
            self.has_input[k, i] = True
            self.listed[k, i] = False
            for j in s.neighbours:
                if 1 <= j <= self.n:
                    self.listed[k, i, j - 1] = True

    def complete(self, k: int) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = []
        while self.completed < min(k, self.steps - 1):
            self.completed += 1
            edges = mutual_pairs(self.listed[self.completed])
            out += pair_events(self.completed * PERIOD, self.edges, edges)
            self.edges = edges
        return out

    def asymmetric(self) -> int:
        both = self.has_input[:, :, None] & self.has_input[:, None, :]
        return int((self.listed & ~mutual(self.listed) & both).sum())

    def neighbours_csv(self) -> str:
        lines = ["t,agent,neighbours,cell\n"]
        for k, i in zip(*np.nonzero(self.has_input), strict=True):
            ids = " ".join(str(j + 1) for j in np.flatnonzero(self.listed[k, i]))
            c = self.cells.get((int(k), int(i)))
            cell = f"{c[0]} {c[1]}" if c else ""
            lines.append(f"{k * PERIOD:.9f},{i + 1},{ids},{cell}\n")
        return "".join(lines)


def random_states(n: int, steps: int, seed: int) -> list[AgentState]:
    """Each tick's states on a drifting range graph, in a shuffled order a few ticks wide, with
    overwrites, late and missing states and odd ids."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, np.sqrt(n) * 0.5, (n, 2))
    radius = 0.6
    seq = [0] * n
    batches: list[list[AgentState]] = []
    for k in range(steps):
        xy += rng.normal(0, 0.08, xy.shape)  # the range graph switches from tick to tick
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
        batch = []
        for i in range(n):
            if rng.random() < 0.05:  # this robot's state of tick k never arrives
                continue
            nbrs = [int(j) + 1 for j in np.flatnonzero((d[i] < radius) & (np.arange(n) != i))]
            nbrs = [j for j in nbrs if rng.random() > 0.1]  # one-sided: i dropped j, j may keep i
            rng.shuffle(nbrs)
            if rng.random() < 0.2:
                nbrs += [int(rng.choice(ODD_IDS)), n + 1, i + 1]  # outside 1..n, and itself
            if nbrs and rng.random() < 0.2:
                nbrs.append(nbrs[0])  # a repeated id
            seq[i] += 1
            extra: dict[str, Any] = {}
            if rng.random() < 0.1:
                extra["cell"] = [int(rng.integers(-3, 3)), int(rng.integers(-3, 3))]
            input_tick = k if rng.random() > 0.05 else -1  # a state without an input
            batch.append(state(i + 1, seq[i], k, xy[i], nbrs, input_tick, **extra))
            if rng.random() < 0.05:  # overwritten by a later state of the same tick, other neighbours
                seq[i] += 1
                again = [int(j) for j in rng.choice(n, size=int(rng.integers(0, 4)), replace=False) + 1]
                batch.append(state(i + 1, seq[i], k, xy[i] + 0.01, again, k))
        batches.append(batch)
    out: list[AgentState] = []
    for k in range(0, steps, 3):  # three ticks at a time, shuffled: late states of earlier ticks
        window = [s for b in batches[k : k + 3] for s in b]
        out += stable_by_agent_tick([window[j] for j in rng.permutation(len(window))])
    return out


def stable_by_agent_tick(states: list[AgentState]) -> list[AgentState]:
    """The shuffled order, except that each (agent, tick)'s states keep their seq order."""
    slots: dict[tuple[int, int], list[AgentState]] = {}
    for s in states:
        slots.setdefault((s.agent, s.tick), []).append(s)
    for v in slots.values():
        v.sort(key=lambda s: s.seq)
    taken = {key: 0 for key in slots}
    out = []
    for s in states:
        key = (s.agent, s.tick)
        out.append(slots[key][taken[key]])
        taken[key] += 1
    return out


def state(
    agent: int, seq: int, tick: int, xy: np.ndarray, nbrs: list[int], input_tick: int, **extra: Any
) -> AgentState:
    return AgentState(
        agent=agent,
        seq=seq,
        tick=tick,
        t=tick * PERIOD,
        x=float(xy[0]),
        y=float(xy[1]),
        theta=0.1 * agent,
        e_x=0.01 * seq,
        e_y=-0.02,
        theta_e=0.001 * tick,
        v=0.1 + 0.001 * seq,
        omega=0.01,
        input_tick=input_tick,
        neighbours=nbrs,
        **extra,
    )


@pytest.mark.parametrize("n", [12, LARGE_N + 16])
@pytest.mark.parametrize("fold_every", [5, 8192])
def test_sparse_listings_give_the_dense_forms_results(
    n: int, fold_every: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(listings_module, "FOLD_EVERY", fold_every)  # 5: folds mid-tick, then merges
    scenario = lattice_demo(n=n, duration_s=24 * PERIOD)
    r = Recorder(scenario, PERIOD)
    ref = Dense(n, r.steps)
    states = random_states(n, r.steps, seed=n + fold_every)
    q = np.full((r.steps, n, 3), np.nan)
    v = np.full((r.steps, n), np.nan)
    for m, s in enumerate(states):
        r.receive(s)
        ref.add(s)
        q[s.tick, s.agent - 1] = (s.x, s.y, s.theta)
        if s.input_tick >= 0:
            v[s.input_tick, s.agent - 1] = s.v
        if m % 97 == 0:  # ticks complete while late states of them still come (events: as listed then)
            k = max(s.tick - 2, -1)
            assert r.complete(k) == ref.complete(k)
            assert (r.mutual(s.tick) == mutual(ref.listed[s.tick])).all()  # reads fold a tick mid-way
    assert r.complete(r.steps - 1) == ref.complete(r.steps - 1)
    assert ref.completed == r.completed == r.steps - 1

    for k in range(r.steps):
        assert (r.listing(k) == ref.listed[k]).all(), k
        assert (r.mutual(k) == mutual(ref.listed[k])).all(), k
        assert r.snapshot(k)["edges"] == [(i + 1, j + 1) for i, j in sorted(mutual_pairs(ref.listed[k]))]
    assert (r.mutual(-1) == mutual(ref.listed[-1])).all()
    assert np.array_equal(r.q, q, equal_nan=True) and np.array_equal(r.v, v, equal_nan=True)  # later states won
    assert r.asymmetric_samples() == ref.asymmetric() > 0
    assert (r.has_input == ref.has_input).all()

    run, _ = r.to_run()
    dense = mutual(ref.listed[: run.t.size])
    assert dense[..., np.arange(n), np.arange(n)].any()  # self-listings are on the diagonal, as before
    assert isinstance(run.adjacency, SparseAdjacency) == (n > LARGE_N)
    assert (np.asarray(run.adjacency) == dense).all()
    assert (edge_counts(run.adjacency) == edge_counts(dense)).all()
    assert all((run.adjacency[k] == dense[k]).all() for k in range(run.t.size))
    assert summarise(run, scenario, "lockstep", []) == summarise(
        dataclasses.replace(run, adjacency=dense), scenario, "lockstep", []
    )

    r.write(tmp_path, "lockstep", "completed", {})
    assert (tmp_path / "neighbours.csv").read_text() == ref.neighbours_csv()


def test_sparse_adjacency_acts_as_its_dense_array() -> None:
    rng = np.random.default_rng(3)
    dense = rng.random((5, 7, 7)) < 0.2
    a = SparseAdjacency(7, [np.flatnonzero(d) for d in dense])
    assert a.shape == dense.shape and len(a) == 5 and a.ndim == 3 and a.dtype == np.dtype(bool)
    assert (np.asarray(a) == dense).all() and (a[1:4] == dense[1:4]).all() and (a[::-2] == dense[::-2]).all()
    assert (a[-1] == dense[-1]).all() and (a[np.int64(2)] == dense[2]).all() and (a[2, 3] == dense[2, 3]).all()
    assert [(x == y).all() for x, y in zip(a, dense, strict=True)] == [True] * 5
    for axis in [(-1, -2), (1, 2), (2, 1), None, 0, (0, 1)]:
        assert np.array_equal(np.sum(a, axis=axis), np.sum(dense, axis=axis)), axis
    assert np.sum(a, axis=(-1, -2)).dtype == np.sum(dense, axis=(-1, -2)).dtype
    with pytest.raises(IndexError):
        a[5]


def test_fold_listing_replaces_rows_and_drops_ids_outside_the_formation() -> None:
    n = 4
    keys = fold_listing(None, {0: [2, 3, 3, 0, 5], 2: [1, 2**64 - 1], 3: []}, n)
    assert keys.tolist() == [0 * n + 1, 0 * n + 2, 2 * n + 0]
    keys = fold_listing(keys, {0: [4], 1: [1, -7]}, n)  # robot 0's list replaced, 2's kept
    assert keys.tolist() == [0 * n + 3, 1 * n + 0, 2 * n + 0]


def test_edge_key_events_are_pair_events() -> None:
    rng = np.random.default_rng(8)
    n = 30
    before: set[tuple[int, int]] | None = None
    keys_before = None
    for _ in range(20):
        a = np.triu(rng.random((n, n)) < 0.1, 1)
        after = {(int(i), int(j)) for i, j in zip(*np.nonzero(a), strict=True)}
        keys_after = np.array(sorted(i * n + j for i, j in after), dtype=np.int64)
        assert edge_key_events(0.5, keys_before, keys_after, n) == pair_events(0.5, before, after)
        before, keys_before = after, keys_after
