"""Fixtures of the command-line tests: no SWARM_* of the machine, a launch that records its plan
instead of starting processes, and the resource check of a fixed machine."""

from __future__ import annotations

import os
from typing import Any

import pytest

from swarm.runtime.launch import launcher, resources
from swarm.runtime.launch.plan import Plan
from swarm.runtime.launch.result import LaunchResult


@pytest.fixture(autouse=True)
def clean_env(monkeypatch: pytest.MonkeyPatch) -> pytest.MonkeyPatch:
    for name in list(os.environ):
        if name.upper().startswith("SWARM_"):
            monkeypatch.delenv(name)
    monkeypatch.setattr(resources, "available_memory_mib", lambda: 24 * 1024.0)
    monkeypatch.setattr(resources, "cores", lambda: 2)
    return monkeypatch


@pytest.fixture
def launched(monkeypatch: pytest.MonkeyPatch) -> list[Plan]:
    """`swarm launch` plans, recorded by a stand-in launcher that starts nothing."""
    plans: list[Plan] = []

    def fake(plan: Plan, *, status: bool = True, console: Any = None) -> LaunchResult:
        plans.append(plan)
        return LaunchResult(0, plan.out_dir, None)

    monkeypatch.setattr(launcher, "launch", fake)
    return plans
