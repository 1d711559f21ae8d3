"""A recorded run: what the simulators produce and the results writer reads."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from swarm.geometry import FloatArray
from swarm.graph import BoolArray


@dataclass
class Run:
    """Samples at times t (T,) for N robots. Arrays are (T, N, ...)."""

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
    adjacency: BoolArray  # (T, N, N)
    events: list[dict[str, object]] = field(default_factory=list)

    @property
    def size(self) -> int:
        return int(self.q.shape[1])

    @staticmethod
    def allocate(steps: int, n: int) -> Run:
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
        )
