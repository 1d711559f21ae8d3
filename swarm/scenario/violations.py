"""A broken condition of a theorem (Violation), and what the checks of every chapter share: the
reference sampled densely, its feedforward extremes, the worst-case graph, the symmetric-gains
check. swarm.scenario.conditions gathers the checks; swarm.scenario.chapters holds Chapters 3 and 5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from swarm.core.geometry import FloatArray
from swarm.core.graph import complete_graph
from swarm.core.reference import desired_states
from swarm.scenario.model import Scenario

#: Below this |v_i^d| (m/s) the feedforward speed counts as not bounded away from zero.
MIN_FEEDFORWARD_SPEED = 1e-3


@dataclass(frozen=True)
class Violation:
    """A condition (its id, usable in allow_violations) that the scenario breaks, with the numbers."""

    condition: str
    message: str


def reference_samples(s: Scenario, per_second: float = 200.0) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(t, v_i^d, omega_i^d): the analytic reference sampled densely, per_second samples a second."""
    n = max(2, int(math.ceil(s.duration_s * per_second)) + 1)
    t = np.linspace(0.0, s.duration_s, n)
    d = desired_states(s.reference.trajectory, s.reference.shape, t, s.reference.heading)
    return t, d.v, d.omega


def feedforward_extremes(s: Scenario, samples_per_second: float = 200.0) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(sup |v_i^d|, sup |omega_i^d|, inf |v_i^d|) over the run, sampled densely on the analytic reference."""
    _, v, omega = reference_samples(s, samples_per_second)
    return np.max(np.abs(v), axis=0), np.max(np.abs(omega), axis=0), np.min(np.abs(v), axis=0)


def worst_adjacency(s: Scenario) -> np.ndarray:
    g = s.formation_gains()
    return complete_graph(s.size) if g.adjacency is None else g.adjacency


def symmetric_gains_violation(pair_sigma: FloatArray, edges: NDArray[Any]) -> Violation | None:
    """symmetric-gains on the first edge i < j of `edges` with C_ij^sigma != C_ji^sigma (None if there is none):
    the Chapter 4 condition, for a whole Chapter 4 formation and for the Chapter 4 robots of a mixed one."""
    asym = edges & np.any(pair_sigma != np.transpose(pair_sigma, (1, 0, 2)), axis=2)
    if not asym.any():
        return None
    i, j = np.argwhere(np.triu(asym))[0]
    return Violation(
        "symmetric-gains",
        f"C_ij^sigma != C_ji^sigma: C_{i + 1}{j + 1} = "
        f"{pair_sigma[i, j].tolist()} but C_{j + 1}{i + 1} = {pair_sigma[j, i].tolist()}",
    )
