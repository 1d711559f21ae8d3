"""Small builders shared by the core tests."""

from __future__ import annotations

from typing import Any

from swarm.scenario import Scenario


def scenario(**overrides: Any) -> Scenario:
    """A 3-robot circle scenario to vary; overrides are top-level scenario fields (as dicts)."""
    base: dict[str, Any] = {
        "name": "test",
        "duration_s": 5.0,
        "dt_s": 0.01,
        "reference": {
            "trajectory": {"kind": "circle", "centre": [0.0, 0.0], "radius_m": 2.0, "rate_rad_s": 0.2},
            "shape": {"kind": "constant", "offsets_m": [[0.0, 0.3], [0.3, -0.2], [-0.3, -0.2]]},
        },
        "robots": [{"id": i, "initial": [0.0, 0.0, 0.0]} for i in (1, 2, 3)],
        "gains": {"c_e": [1.0, 2.0], "c_theta": 1.0, "c_sigma": [1.0, 2.0]},
        "graph": {"kind": "chain"},
    }
    base.update(overrides)
    return Scenario.model_validate(base)
