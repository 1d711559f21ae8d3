"""Small builders shared by the core tests."""

from __future__ import annotations

import fcntl
import functools
import os
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import pytest

from swarm.scenario import Scenario, load_scenario
from swarm.sim import Run, events, simulate

T = TypeVar("T")


def once_per_run(key: str, compute: Callable[[], T]) -> T:
    """compute() once per test run, also across pytest-xdist's workers (which take the tests of one
    file in turns): the first worker to ask computes it under a lock and pickles it to the run's
    directory (TESTS_SHARED_RUN_DIR, made and removed by tests/conftest.py); the others wait for it
    and read it. Outside pytest: every call computes. Read the result, never change it."""
    where = os.environ.get("TESTS_SHARED_RUN_DIR")
    if where is None:
        return compute()
    done = Path(where) / f"{key}.pickle"
    with open(done.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if done.exists():
            value: T = pickle.loads(done.read_bytes())
            return value
        value = compute()
        partial = done.with_suffix(".partial")
        partial.write_bytes(pickle.dumps(value))
        partial.replace(done)
        return value


@functools.cache
def shipped_run(name: str) -> Run:
    """The discrete simulation of a shipped scenario as it ships, once per test run: several tests
    check claims of the same run, on either xdist worker (thesis-4.3.1, 4.3.2, 4.3.3, 4.4 in
    test_thesis_scenarios, the Chapter 3 and 5 scenarios and the mixed formation in
    test_integration_laws)."""
    return once_per_run(f"shipped-{name}", lambda: simulate(load_scenario(name)))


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


def coarser_reference(monkeypatch: pytest.MonkeyPatch, rtol: float = 1e-8) -> None:
    """The continuous simulator at rtol (atol rtol / 10) instead of its 1e-12, for a test that uses it
    as the reference for a gap of first order in dt (1e-5 m and up): DOP853's error at 1e-8 is
    below 1e-9 m there, so the gap and its ratios do not move in their printed digits. Never for a
    test about the integration's own accuracy (feedforward exactness, W non-increasing)."""
    monkeypatch.setattr(events, "RTOL", rtol)
    monkeypatch.setattr(events, "ATOL", rtol / 10)
