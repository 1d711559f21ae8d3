"""The supervisor's live view of a recording: each tick's metrics (I, V, components, edges, the
closest pair) from what has arrived, and the Metrics message it publishes. On the graph's edges
and all pairs' distances once (pdist): a thousand robots cost a few ms, not the N x N arrays'
hundreds (the results' metrics are computed from the whole run at the end)."""

from __future__ import annotations

from collections.abc import Collection, Mapping
from typing import Any, Protocol

import numpy as np

# The recorder finds components and the closest pair every metrics period with scipy, which
# swarm.core imports only where it is used (robot processes never load it): loaded here, as the
# supervisor starts, its memory is taken before the mission, not in the middle of it.
import scipy.sparse.csgraph
import scipy.spatial  # noqa: F401

from swarm.core.gains import FormationGains
from swarm.core.graph import component_count
from swarm.core.laws import LawConfig
from swarm.core.metrics import closest_pair, formation_index, lyapunov_on_edges
from swarm.runtime.protocol.messages import AgentState, Metrics
from swarm.runtime.recording.listings import Listings
from swarm.scenario import Scenario


class Recording(Protocol):
    """What the live view reads of a recording (swarm.runtime.recording.recorder.Recorder is one)."""

    scenario: Scenario
    gains: FormationGains
    period_s: float
    steps: int
    n: int
    q: np.ndarray  # (steps, n, 3), NaN where no state arrived
    e: np.ndarray
    theta_e: np.ndarray
    listings: Listings
    latest: dict[int, AgentState]


def snapshot(rec: Recording, k: int) -> dict[str, Any]:
    """Live metrics at tick k from what has arrived (agents without data are left out)."""
    k = max(0, min(k, rec.steps - 1))
    have = ~np.isnan(rec.q[k, :, 0])
    idx = np.flatnonzero(have)
    l = rec.scenario.reference.shape.evaluate(np.array([k * rec.period_s])).l[0]
    i_e, j_e = np.divmod(rec.listings.edge_keys(k), rec.n)
    edges = list(zip(i_e.tolist(), j_e.tolist(), strict=True))  # sorted
    local = np.full(rec.n, -1)
    local[idx] = np.arange(idx.size)
    pairs = np.array([(local[i], local[j]) for i, j in edges if have[i] and have[j]], dtype=np.int64)
    pairs = pairs.reshape(-1, 2)
    a, b = np.concatenate((pairs[:, 0], pairs[:, 1])), np.concatenate((pairs[:, 1], pairs[:, 0]))
    i_val = float(formation_index(rec.q[k, idx, :2], l[idx])) if idx.size > 1 else 0.0
    law, g = rec.scenario.law if isinstance(rec.scenario.law, LawConfig) else LawConfig(), rec.gains
    c_pair = g.pair_sigma[idx[a], idx[b]]
    e, th = rec.e[k, idx], rec.theta_e[k, idx]
    v_val = lyapunov_on_edges(law, e, th, g.c_e[idx], a, b, c_pair) if idx.size else 0.0
    comps = component_count(idx.size, pairs[:, 0], pairs[:, 1])
    d_min, pair = closest_pair(rec.q[k, idx, :2])
    return {
        "min_distance_m": d_min,
        "min_pair": [int(idx[j]) + 1 for j in pair],
        "t": k * rec.period_s,
        "tick": k,
        "I": i_val,
        "V": v_val,
        "components": comps,
        "edges": [(i + 1, j + 1) for i, j in edges],
        "e_norm": {str(i + 1): float(np.linalg.norm(rec.e[k, i])) for i in idx},
    }


def metrics(
    rec: Recording, k: int, alive: Collection[int], dropped_by_supervisor: Mapping[str, int], mode: str
) -> Metrics:
    """The live Metrics message of tick k; loop health and drops from each agent's latest state."""
    snap, latest = snapshot(rec, k), rec.latest
    dropped = dict(dropped_by_supervisor)
    for s in latest.values():
        for reason, n in s.dropped.items():
            dropped[reason] = dropped.get(reason, 0) + n
    return Metrics(
        t=snap["t"],
        tick=k,
        alive=sorted(alive),
        I=snap["I"],
        V=snap["V"],
        components=snap["components"],
        edges=snap["edges"],
        e_norm=snap["e_norm"],
        loop_period_s={str(a): s.loop_period_s for a, s in latest.items()},
        deadline_misses={str(a): s.deadline_misses for a, s in latest.items()},
        nbr_age_max_s={str(a): s.nbr_age_max_s for a, s in latest.items()},
        dropped=dropped,
        progress=min(1.0, k / max(1, rec.steps - 1)),
        mode=mode,
        min_distance_m=snap["min_distance_m"],
        min_pair=snap["min_pair"],
        safety_active=sorted(a for a, s in latest.items() if s.safety_active),
    )
