"""One message must not take a formation down: forged and absurd messages over the in-memory bus.

Each attack runs against thesis-4.4 in realtime (4 robots, 50 Hz, 3 s) and is compared with a
clean run of the same length: the mission completes, the final errors stay within 2x of the
clean run's, and the drop counters name the message.
"""

from __future__ import annotations

import asyncio
import math
from pathlib import Path
from typing import Any

import pytest

from swarm.runtime.bus import MemoryBus
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import (
    AgentState,
    Clock,
    Control,
    Decoder,
    Perturb,
    PerturbAck,
    Reference,
    Tick,
    encode,
)
from swarm.runtime.supervisor.supervisor import Supervisor, request_perturbation
from swarm.scenario import load_scenario

from .formation_in_memory import run_in_memory

DURATION = 3.0
SCENARIO = load_scenario("thesis-4.4").replace(duration_s=DURATION)
KEYS = Keys(SCENARIO.formation)


async def until(sup: Supervisor, t: float) -> None:
    while sup.mission_time() < t or sup.t0 is None:
        await asyncio.sleep(0.01)


async def run_id(bus: MemoryBus) -> str:
    """What an eavesdropper learns: the run id from the reference the supervisor serves."""
    for r in await bus.request(KEYS.reference):
        return Decoder(Reference).decode(r.payload).run  # type: ignore[no-any-return]
    return ""


def final_errors(summary: dict[str, Any]) -> list[float]:
    return list(summary["metrics"]["final_e_norm_m"])


@pytest.fixture(scope="module")
def clean(tmp_path_factory: pytest.TempPathFactory) -> list[float]:
    summary, _ = run_in_memory(SCENARIO, tmp_path_factory.mktemp("clean"), "realtime")
    assert summary["runtime"]["stopped"] == "completed"
    return final_errors(summary)


def agent_drops(summary: dict[str, Any]) -> dict[str, int]:
    total: dict[str, int] = {}
    for counts in summary["runtime"]["dropped_by_agents"].values():
        for reason, n in counts.items():
            total[reason] = total.get(reason, 0) + n
    return total


def attacked(tmp_path: Path, clean: list[float], attack: Any) -> dict[str, Any]:
    summary, _ = run_in_memory(SCENARIO, tmp_path, "realtime", attack=attack)
    assert summary["runtime"]["stopped"] == "completed", summary["runtime"]
    got = final_errors(summary)
    assert all(g <= 2 * c + 1e-3 for g, c in zip(got, clean, strict=True)), (got, clean)
    return summary


def test_a_forged_clock_jump_is_refused(tmp_path: Path, clean: list[float]) -> None:
    async def attack(bus: MemoryBus, sup: Supervisor) -> None:
        await until(sup, 1.0)
        run = await run_id(bus)
        bus.put(KEYS.clock, encode(Clock(seq=10**9, t=1e9, run=run)))
        for _ in range(20):
            bus.put(KEYS.clock, encode(Clock(seq=10**9, t=sup.mission_time() + 5.0, run=run)))
        bus.put(KEYS.clock, encode(Clock(seq=1, t=1e9)))  # without the run id

    drops = agent_drops(attacked(tmp_path, clean, attack))
    assert drops.get("clock_jump", 0) >= 4 * 21 and drops.get("foreign_run", 0) >= 4


def robot_2_pulling(**fields: Any) -> AgentState:
    """A forged state of robot 2 at the origin with large errors (what its neighbours would follow);
    `fields`: the sequence number, tick and time that make it a forgery."""
    return AgentState(agent=2, x=0.0, y=0.0, theta=0.0, e_x=5.0, e_y=5.0, theta_e=1.0, **fields)


def test_a_state_from_the_future_does_not_hijack_a_robot(tmp_path: Path, clean: list[float]) -> None:
    async def attack(bus: MemoryBus, sup: Supervisor) -> None:
        await until(sup, 1.0)
        forged = robot_2_pulling(seq=10**12, tick=5 * 10**10, t=1e9, candidates=[1, 3, 4])
        bus.put(KEYS.state(2), encode(forged))
        bus.put(KEYS.state(2), encode(robot_2_pulling(seq=2**64 - 1, tick=60, t=sup.mission_time())))

    drops = agent_drops(attacked(tmp_path, clean, attack))
    assert drops.get("future", 0) >= 3 and drops.get("seq_jump", 0) >= 3


def test_forged_control_ticks_and_references_are_refused(tmp_path: Path, clean: list[float]) -> None:
    async def attack(bus: MemoryBus, sup: Supervisor) -> None:
        await until(sup, 1.0)
        bus.put(KEYS.control, encode(Control(command="stop", reason="forged")))
        nan_centre = SCENARIO.model_dump_json().replace('"centre":[0.9,0.0]', '"centre":[NaN,0.0]')
        assert "NaN" in nan_centre
        bus.put(KEYS.reference, encode(Reference(revision=99, scenario_json=nan_centre, mode="realtime")))
        await asyncio.sleep(0.1)  # a pending reference is taken at the next tick; the newest wins
        one = load_scenario("thesis-4.3.1").replace(formation=SCENARIO.formation)
        bus.put(KEYS.reference, encode(Reference(revision=100, scenario_json=one.model_dump_json(), mode="realtime")))
        await asyncio.sleep(0.1)
        for k in range(2_000):
            bus.put(KEYS.tick, encode(Tick(k=k, t=k * 0.02)))

    summary = attacked(tmp_path, clean, attack)
    drops = agent_drops(summary)
    assert drops.get("foreign_run", 0) >= 4 and drops.get("wrong_mode", 0) >= 4 * 2_000
    assert drops.get("bad_reference", 0) >= 8


def test_absurd_perturbations_are_refused_and_never_held(tmp_path: Path, clean: list[float]) -> None:
    acks: list[PerturbAck] = []

    async def attack(bus: MemoryBus, sup: Supervisor) -> None:
        await until(sup, 1.0)
        acks.append(await request_perturbation(bus, SCENARIO.formation, 2, 1e12, 0.0, timeout_s=2.0))
        acks.append(await request_perturbation(bus, SCENARIO.formation, 3, 1e308, 1e308, timeout_s=2.0))
        late = Perturb(agent=4, dx=0.1, dy=0.0, t_apply=1e9)
        for _ in range(200):
            for r in await bus.request(KEYS.agent_perturb(4), encode(late), timeout_s=1.0):
                acks.append(Decoder(PerturbAck).decode(r.payload))

    summary = attacked(tmp_path, clean, attack)
    assert acks and not any(a.applied for a in acks)
    assert all(a.error for a in acks)
    assert agent_drops(summary).get("bad_perturbation", 0) >= 200
    assert not any(math.isnan(e) for e in final_errors(summary))
