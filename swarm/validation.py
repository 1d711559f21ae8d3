"""Cross-checks between simulator modes: how far the sampled loop is from the continuous one."""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm.scenario import Scenario
from swarm.sim import simulate_continuous, simulate_discrete


def mode_difference(s: Scenario, dts: list[float]) -> list[dict[str, Any]]:
    """RMS and max position difference of discrete runs at each dt against one continuous run.

    The continuous run is sampled on the coarsest dt's grid; each discrete run is compared on it
    (every dt must divide the coarsest one).
    """
    coarse = max(dts)
    reference = simulate_continuous(s.replace(dt_s=coarse))
    rows = []
    for dt in dts:
        ratio = coarse / dt
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"dt = {dt} does not divide the coarsest dt = {coarse}")
        run = simulate_discrete(s.replace(dt_s=dt))
        q = run.q[:: int(round(ratio))][: reference.t.size]
        diff = np.linalg.norm(q[..., :2] - reference.q[..., :2], axis=-1)
        rows.append({"dt_s": dt, "rms_m": float(np.sqrt(np.mean(diff**2))), "max_m": float(diff.max())})
    return rows
