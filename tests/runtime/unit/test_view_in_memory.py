"""The view keys: past the observers' budget each robot also puts every n-th state on its own view
key (swarm/runtime/protocol/cadence.py, view_stride), ticks staggered by id; in lockstep and below the budget
none. Over the in-memory bus, robots in hosts and alone."""

from __future__ import annotations

import collections
from pathlib import Path

import pytest

from swarm.runtime.bus import MemoryBus, Sample
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import AgentState, Decoder
from swarm.runtime.supervisor.supervisor import Supervisor
from swarm.scenario import load_scenario

from .formation_in_memory import run_in_memory

SCENARIO = load_scenario("thesis-4.4").replace(duration_s=1.0)  # 4 robots, 50 Hz: 200 states/s
KEYS = Keys(SCENARIO.formation)
HOSTS = [[1, 2, 3], [4]]


def run_watching_views(tmp_path: Path, mode: str) -> list[Sample]:
    seen: list[Sample] = []

    async def watch(bus: MemoryBus, _sup: Supervisor) -> None:
        bus.subscribe(KEYS.all_views, seen.append)  # held until the run's sessions close

    summary, _ = run_in_memory(SCENARIO, tmp_path, mode, HOSTS, attack=watch)
    assert summary["runtime"]["stopped"] == "completed"
    return seen


def test_past_the_budget_each_robot_puts_every_nth_state_on_its_view_key(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import swarm.runtime.protocol.cadence as cadence

    monkeypatch.setattr(cadence, "VIEW_BUDGET_HZ", 60.0)  # 200 states/s: every 4th
    assert cadence.view_stride(4, 0.02, "realtime") == 4
    decode = Decoder(AgentState).decode
    ticks: dict[int, list[int]] = collections.defaultdict(list)
    for s in run_watching_views(tmp_path, "realtime"):
        msg = decode(s.payload)
        assert KEYS.agent_of(s.key) == msg.agent and msg.stage == 0
        assert (msg.tick + msg.agent) % 4 == 0, (msg.agent, msg.tick)
        ticks[msg.agent].append(msg.tick)
    assert sorted(ticks) == [1, 2, 3, 4]
    steps = round(SCENARIO.duration_s / SCENARIO.dt_s)
    for agent, got in ticks.items():
        assert got == sorted(set(got)), agent  # each once, in order
        assert len(got) >= 0.5 * steps / 4, (agent, got)  # a loaded run may skip ticks, not most


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_no_view_in_lockstep_or_within_the_budget(tmp_path: Path, mode: str) -> None:
    assert run_watching_views(tmp_path, mode) == []
