"""A recorded run: what the simulators produce and the results writer reads."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from swarm.core.geometry import FloatArray
from swarm.core.graph import AdjacencySeries, BoolArray
from swarm.core.metrics import LARGE_N, closest_pair
from swarm.core.step import Commands, Observation

#: Pair distances (samples x pairs) computed at once when a whole run's closest pairs are found.
_PAIR_BUDGET = 2_000_000


@dataclass
class Run:
    """Samples at times t (T,) for N robots. Arrays are (T, N, ...).

    The optional fields default to None: `plant_state` (T, N, W - 3) holds the plants' states
    beyond the pose (car-likes' phi, dynamic unicycles' v, omega); `safety_*` (T, N) what the
    safety filter did; `min_distance` (T,) and `min_pair` (T, 2) (0-based robot indices) the
    closest pair at each sample (`finish` computes them from q). `adjacency` is any
    swarm.core.graph.AdjacencySeries: a (T, N, N) bool array (what `allocate` makes, the only kind
    `record` writes to), or a SparseAdjacency (a large distributed recording).
    """

    t: FloatArray
    q: FloatArray  # (T, N, 3)
    p_d: FloatArray  # (T, N, 2)
    theta_d: FloatArray  # (T, N)
    e: FloatArray  # (T, N, 2)
    theta_e: FloatArray  # (T, N)
    v: FloatArray  # (T, N) commanded by the law
    omega: FloatArray
    v_applied: FloatArray
    omega_applied: FloatArray
    adjacency: AdjacencySeries  # (T, N, N)
    events: list[dict[str, object]] = field(default_factory=list)
    plant_state: FloatArray | None = None
    safety_active: BoolArray | None = None
    safety_feasible: BoolArray | None = None
    safety_h_min: FloatArray | None = None
    min_distance: FloatArray | None = None
    min_pair: NDArray[np.int64] | None = None

    @property
    def size(self) -> int:
        return int(self.q.shape[1])

    def record(self, k: int, obs: Observation, cmd: Commands, adjacency: BoolArray) -> None:
        """Store sample k: the states at t_k, their desired states and errors, and the tick's inputs."""
        self.t[k] = obs.t
        self.q[k] = obs.q
        self.p_d[k], self.theta_d[k] = obs.p_d, obs.theta_d
        self.e[k], self.theta_e[k] = obs.e, obs.theta_e
        self.v[k], self.omega[k] = cmd.v, cmd.omega
        self.v_applied[k], self.omega_applied[k] = cmd.v_applied, cmd.omega_applied
        dense = self.adjacency
        assert isinstance(dense, np.ndarray), "a Run is recorded into as allocated: dense"
        dense[k] = adjacency
        if self.plant_state is not None and obs.state is not None:
            self.plant_state[k] = obs.state[:, 3:]
        if self.safety_active is not None and cmd.safety is not None:
            assert self.safety_feasible is not None and self.safety_h_min is not None
            self.safety_active[k] = cmd.safety.active
            self.safety_feasible[k] = cmd.safety.feasible
            self.safety_h_min[k] = cmd.safety.h_min

    def finish(self) -> None:
        """Compute the per-sample closest pairs (min_distance, min_pair) from q."""
        self.min_distance, self.min_pair = closest_pairs(self.q)

    def proximity(self) -> tuple[FloatArray, NDArray[np.int64]]:
        """(min_distance (T,), min_pair (T, 2)), computed now if the recorder did not."""
        if self.min_distance is None or self.min_pair is None:
            self.finish()
        assert self.min_distance is not None and self.min_pair is not None
        return self.min_distance, self.min_pair

    @staticmethod
    def allocate(steps: int, n: int, width: int = 3, safety: bool = False) -> Run:
        z = lambda *shape: np.zeros((steps, n, *shape))  # noqa: E731
        return Run(
            t=np.zeros(steps),
            q=z(3),
            p_d=z(2),
            theta_d=z(),
            e=z(2),
            theta_e=z(),
            v=z(),
            omega=z(),
            v_applied=z(),
            omega_applied=z(),
            adjacency=np.zeros((steps, n, n), dtype=bool),
            plant_state=z(width - 3) if width > 3 else None,
            safety_active=np.zeros((steps, n), dtype=bool) if safety else None,
            safety_feasible=np.ones((steps, n), dtype=bool) if safety else None,
            safety_h_min=np.full((steps, n), np.inf) if safety else None,
        )


def closest_pairs(q: FloatArray) -> tuple[FloatArray, NDArray[np.int64]]:
    """The smallest pair distance at each sample of q (T, N, >= 2) and its pair (T, 2) (inf, (-1, -1) if N < 2)."""
    t, n = q.shape[0], q.shape[1]
    d_min = np.full(t, np.inf)
    pair = np.full((t, 2), -1, dtype=np.int64)
    if n < 2:
        return d_min, pair
    if n > LARGE_N:  # a k-d tree per sample: a thousand robots' run in seconds
        for k in range(t):
            d_min[k], pair[k] = closest_pair(q[k, :, :2])
        return d_min, pair
    iu, ju = np.triu_indices(n, 1)
    chunk = max(1, _PAIR_BUDGET // iu.size)
    for a in range(0, t, chunk):
        p = q[a : a + chunk, :, :2]
        d = np.linalg.norm(p[:, iu] - p[:, ju], axis=-1)  # (C, pairs)
        k = np.argmin(d, axis=1)
        d_min[a : a + chunk] = d[np.arange(d.shape[0]), k]
        pair[a : a + chunk] = np.stack((iu[k], ju[k]), axis=-1)
    return d_min, pair


def forward_fill(a: np.ndarray) -> np.ndarray:
    """Forward-fill NaNs along axis 0 (then back-fill the start, then zeros)."""
    out = a.copy()
    for k in range(1, out.shape[0]):
        gap = np.isnan(out[k])
        out[k][gap] = out[k - 1][gap]
    for k in range(out.shape[0] - 2, -1, -1):
        gap = np.isnan(out[k])
        out[k][gap] = out[k + 1][gap]
    return np.nan_to_num(out)
