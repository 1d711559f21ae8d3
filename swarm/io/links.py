"""Which links of the communication graph existed when: a run's adjacency as spans per robot pair.

A link is a mutual edge (both robots list each other, swarm.core.graph.mutual); its span runs from
the first sample it exists at to the first sample it no longer does (or the run's end). The
replay's graph frames (swarm/io/replay.py) and the links timeline figure (swarm/io/plots.py) are
drawn from these.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm.core.geometry import FloatArray

Pair = tuple[int, int]  # 1-based robot ids, a < b


@dataclass(frozen=True)
class LinkSpan:
    """The link a-b existed over [start_s, end_s) (to the run's end: end_s is its last sample's t)."""

    a: int
    b: int
    start_s: float
    end_s: float


@dataclass(frozen=True)
class LinkHistory:
    """The graph of a run as its changes: at change_s[k] the links became graphs[k] (until the next)."""

    n: int
    change_s: FloatArray  # (C,) sample times at which the set of links changed (the first sample too)
    change_index: np.ndarray  # (C,) the samples those are
    graphs: tuple[frozenset[Pair], ...]  # (C,) the links from each change on
    end_s: float  # the run's last sample

    def spans(self) -> list[LinkSpan]:
        """Every link's spans, ordered by pair then start."""
        out: list[LinkSpan] = []
        open_at: dict[Pair, float] = {}
        bounds = [*self.change_s.tolist(), self.end_s]
        for k, links in enumerate(self.graphs):
            t = bounds[k]
            for pair in sorted(set(open_at) - links):
                out.append(LinkSpan(*pair, open_at.pop(pair), t))
            for pair in links - set(open_at):
                open_at[pair] = t
        out += [LinkSpan(*pair, t0, self.end_s) for pair, t0 in open_at.items()]
        return sorted(out, key=lambda s: (s.a, s.b, s.start_s))

    def pairs(self) -> list[Pair]:
        """The pairs that were linked at some time, in order."""
        return sorted(set().union(*self.graphs)) if self.graphs else []

    def at(self, k: int) -> frozenset[Pair]:
        """The links at sample k."""
        c = int(np.searchsorted(self.change_index, k, side="right")) - 1
        return self.graphs[c] if c >= 0 else frozenset()

    def counts(self, samples: int) -> np.ndarray:
        """The number of links at each of the run's samples (samples,)."""
        out = np.zeros(samples, dtype=np.int64)
        for k, links in enumerate(self.graphs):
            out[int(self.change_index[k]) :] = len(links)
        return out


def _pairs_of(a: Any) -> frozenset[Pair]:
    i, j = np.nonzero(np.triu(np.asarray(a, dtype=bool) & np.asarray(a, dtype=bool).T, 1))
    return frozenset(zip((i + 1).tolist(), (j + 1).tolist(), strict=True))


def link_history(t: FloatArray, adjacency: Any) -> LinkHistory:
    """The changes of an adjacency series (T, N, N) (a dense array or a swarm.core.graph
    SparseAdjacency: anything whose [k] is sample k's (N, N) bool array) at sample times t (T,)."""
    samples = len(t)
    n = int(adjacency.shape[-1]) if samples else 0
    changes: list[int] = []
    graphs: list[frozenset[Pair]] = []
    if isinstance(adjacency, np.ndarray) and samples:
        flat = adjacency.reshape(samples, -1)
        changed = np.flatnonzero(np.any(flat[1:] != flat[:-1], axis=1)) + 1
        for k in [0, *changed.tolist()]:
            links = _pairs_of(adjacency[k])
            if not graphs or links != graphs[-1]:
                changes.append(k)
                graphs.append(links)
    else:
        for k in range(samples):
            links = _pairs_of(adjacency[k])
            if not graphs or links != graphs[-1]:
                changes.append(k)
                graphs.append(links)
    index = np.array(changes, dtype=np.int64)
    return LinkHistory(
        n=n,
        change_s=np.asarray(t, dtype=float)[index] if samples else np.zeros(0),
        change_index=index,
        graphs=tuple(graphs),
        end_s=float(t[-1]) if samples else 0.0,
    )


def adjacency_from_events(t: FloatArray, n: int, events: Sequence[dict[str, Any]]) -> np.ndarray:
    """(T, N, N) bool: the graph the run's edge-added / edge-removed events describe at each sample
    (an event at t applies from the first sample at or after t)."""
    adj = np.zeros((len(t), n, n), dtype=bool)
    current = np.zeros((n, n), dtype=bool)
    changes = sorted((float(e["t"]), i, e) for i, e in enumerate(events) if str(e.get("kind", "")).startswith("edge-"))
    c = 0
    for k, tk in enumerate(np.asarray(t, dtype=float).tolist()):
        while c < len(changes) and changes[c][0] <= tk + 1e-9:
            ev = changes[c][2]
            a, b = (int(v) - 1 for v in ev["agents"])
            current[a, b] = current[b, a] = ev["kind"] == "edge-added"
            c += 1
        adj[k] = current
    return adj
