"""The supervisor node over the in-memory bus, against scripted agents (no Zenoh, no processes)."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from swarm.runtime.protocol.messages import (
    LIFECYCLE,
    MAX_LOG_STATES,
    AgentState,
    Decoder,
    Perturb,
    Reference,
    StateLog,
    encode,
)
from swarm.runtime.supervisor.supervisor import SupervisorError, request_perturbation
from swarm.scenario import Perturbation, Scenario, load_scenario
from tests.runtime.unit.supervised import DT, Setup, has_length, run, settle, small, until


def test_reference_is_published_and_answered(tmp_path: Path) -> None:
    async def main() -> None:
        s = Setup(tmp_path, small())
        task = await s.start()
        await until(lambda: bool(s.watch.references))
        ref = s.watch.references[0]
        assert ref.revision == 1 and ref.mode == "lockstep" and ref.period_s == DT
        assert Scenario.model_validate_json(ref.scenario_json) == s.sup.scenario
        s.agents[2].join(hello=False)
        await settle()
        replies = await s.net.session().request(s.keys.reference)
        assert len(replies) == 1 and replies[0].ok
        answered: Reference = Decoder(Reference).decode(replies[0].payload)
        assert answered.revision == 1 and answered.alive == [2]
        s.sup.interrupt()
        summary = await task
        rt = summary["runtime"]
        assert rt["stopped"] == "interrupted" and rt["ticks_recorded"] == 0 and rt["lost"] == []
        assert json.loads((tmp_path / "summary.json").read_text())["runtime"]["stopped"] == "interrupted"

    run(main)


def test_no_tick_before_every_agent_is_live_and_said_hello(tmp_path: Path) -> None:
    async def main() -> None:
        s = Setup(tmp_path, small())
        task = await s.start()
        s.agents[1].join()
        s.agents[2].join()
        s.agents[3].join(hello=False)  # token, no hello yet
        await settle()
        assert all(not a.ticks for a in s.agents.values())
        s.agents[3].state(-1)
        await until(lambda: bool(s.agents[3].ticks))
        assert s.agents[3].ticks[0].k == 0
        await task

    run(main)


def test_join_timeout_names_the_missing_agents(tmp_path: Path) -> None:
    async def main() -> None:
        s = Setup(tmp_path, small(), join_timeout_s=0.05)
        task = await s.start()
        s.agents[1].join()
        with pytest.raises(SupervisorError, match=r"agents \[2, 3\] did not join"):
            await task
        assert s.watch.kinds()[-1] == "stopped"
        assert s.agents[1].stopped is not None and s.agents[1].stopped.command == "stop"

    run(main)


def test_lockstep_tick_waits_for_every_live_agent(tmp_path: Path) -> None:
    async def main() -> None:
        s = Setup(tmp_path, small(), auto=False)
        task = await s.start()
        s.join_all()
        a1, a2, a3 = s.agents.values()
        await until(lambda: len(a1.ticks) == 1)
        a1.state(0)
        a2.state(0)
        await settle()
        assert len(a1.ticks) == 1  # agent 3 has not reported tick 0
        a3.state(0)
        await until(lambda: len(a1.ticks) == 2)
        assert a1.ticks[1].k == 1 and a1.ticks[1].t == pytest.approx(DT)
        a1.state(1)
        a2.state(1)
        await settle()
        assert len(a1.ticks) == 2
        a3.leave()  # agent 3's token goes: tick 1 is complete without it
        await until(lambda: len(a1.ticks) == 3)
        assert "agent-left" in s.watch.kinds()
        for k in range(2, s.sup.mission.steps + 2):
            await until(has_length(a1.ticks, k + 1))
            a1.state(k)
            a2.state(k)
        summary = await task
        assert [t.k for t in a1.ticks] == list(range(s.sup.mission.steps + 2))
        rt = summary["runtime"]
        assert rt["stopped"] == "degraded"  # ran to its end, without agent 3 from tick 1
        assert rt["lost"] == [{"agent": 3, "left_t": DT, "back_t": None, "gap_s": pytest.approx(5 * DT)}]
        assert rt["samples_missing"] == 5  # agent 3, ticks 1 .. 5

    run(main)


def test_every_agent_leaving_ends_the_run(tmp_path: Path) -> None:
    async def main() -> None:
        s = Setup(tmp_path, small(), auto=False)
        task = await s.start()
        s.join_all()
        await until(lambda: len(s.agents[1].ticks) == 1)
        for a in s.agents.values():
            a.leave()
        with pytest.raises(SupervisorError, match="every agent has left"):
            await task

    run(main)


def test_scheduled_perturbations_go_into_their_tick(tmp_path: Path) -> None:
    async def main() -> None:
        p = [
            Perturbation(t_s=2.5 * DT, agent=1, dx_m=0.5, dy_m=-0.25),
            Perturbation(t_s=0.0, agent=3, dx_m=0.1, dy_m=0),
        ]
        s = Setup(tmp_path, small(perturbations=p))
        task = await s.start()
        s.join_all()
        summary = await task
        ticks = s.agents[2].ticks
        assert ticks[0].perturbations == [(3, 0.1, 0.0)]
        assert ticks[3].perturbations == [(1, 0.5, -0.25)]
        assert all(not t.perturbations for t in ticks if t.k not in (0, 3))
        assert all(t.ref_revision == 1 for t in ticks)
        pert = [e for e in s.watch.events if e.kind == "perturbation"]
        assert [(e.agents, e.t, e.detail["source"]) for e in pert] == [
            ([3], 0.0, "schedule"),
            ([1], 3 * DT, "schedule"),
        ]
        assert summary["runtime"]["ticks_recorded"] == 6
        written = [json.loads(x) for x in (tmp_path / "events.jsonl").read_text().splitlines()]
        assert [e["agents"] for e in written if e["kind"] == "perturbation"] == [[3], [1]]

    run(main)


def test_lifecycle_events_in_order(tmp_path: Path) -> None:
    async def main() -> None:
        s = Setup(tmp_path, small())
        task = await s.start()
        s.join_all()
        await task
        kinds = [k for k in s.watch.kinds() if k in LIFECYCLE]
        assert kinds == ["ready", "agent-joined", "agent-joined", "agent-joined", "run-started", "stopped"]
        stopped = s.watch.events[-1]
        assert stopped.kind == "stopped" and stopped.detail["reason"] == "completed" and stopped.detail["run"]
        assert (tmp_path / "trajectory.csv").exists()  # results are on disk once "stopped" is out
        started = next(e for e in s.watch.events if e.kind == "run-started")
        assert started.agents == [1, 2, 3] and started.t == 0.0
        assert s.agents[1].stopped is not None and s.agents[1].stopped.reason == "completed"

    run(main)


def test_drops_are_counted_and_reported(tmp_path: Path) -> None:
    async def main() -> None:
        s = Setup(tmp_path, small(), auto=False)
        task = await s.start()
        s.join_all()
        # Lockstep: the supervisor records the agents' logs (their state keys are the agents' business).
        s.bus.put(s.keys.log(2), b"garbage")
        s.bus.put(s.keys.log(2), encode(StateLog(agent=2, states=[b"garbage"])))
        s.agents[1].bus.put(s.keys.log(2), encode(StateLog(agent=1, states=[encode(_state_of(1))])))  # on 2's key
        s.bus.put(s.keys.log(2), encode(StateLog(agent=2, states=[encode(_state_of(1))])))  # 1's state in 2's log
        s.bus.put(s.keys.log(2), encode(StateLog(agent=2, states=[b""] * (MAX_LOG_STATES + 1))))
        s.bus.put(s.keys.state(2), b"garbage")  # not listened to in lockstep
        for k in range(s.sup.mission.steps + 2):  # agent 2 reports its own drops with its tick-0 state
            await until(has_length(s.agents[2].ticks, k + 1))
            for a in s.agents.values():
                if (a.id, k) == (2, 0):
                    a.state(k, dropped={"malformed": 2})
                else:
                    a.state(k)
        summary = await task
        assert summary["runtime"]["dropped_by_supervisor"] == {"malformed": 2, "unknown_sender": 2, "oversized": 1}
        dropped = [e for e in s.watch.events if e.kind == "messages-dropped"]
        assert len(dropped) == 1 and dropped[0].agents == [2] and dropped[0].detail == {"counts": {"malformed": 2}}

    run(main)


def _state_of(agent: int) -> AgentState:
    return AgentState(agent=agent, seq=99, tick=0, t=0, x=0, y=0, theta=0, e_x=0, e_y=0, theta_e=0)


def test_perturbation_on_demand(tmp_path: Path) -> None:
    async def main() -> None:
        s = Setup(tmp_path, small(), auto=False)
        task = await s.start()
        s.agents[1].join()
        s.agents[2].join()
        await settle()
        client = s.net.session()
        ack = await request_perturbation(client, s.keys.formation, 2, 0.3, -0.1, timeout_s=1.0)
        assert ack.applied and s.agents[2].perturbs == [Perturb(agent=2, dx=0.3, dy=-0.1)]
        ack = await request_perturbation(client, s.keys.formation, 3, 0.3, -0.1, timeout_s=1.0)
        assert not ack.applied and "not running" in ack.error
        ack = await request_perturbation(client, "elsewhere", 1, 0.0, 0.0, timeout_s=0.1)
        assert not ack.applied and "no supervisor of formation 'elsewhere'" in ack.error
        kinds = [(e.kind, e.agents, e.detail.get("source")) for e in s.watch.events if e.kind == "perturbation"]
        assert kinds == [("perturbation", [2], "command")]
        s.sup.interrupt()
        await task

    run(main)


def test_set_reference(tmp_path: Path) -> None:
    async def main() -> None:
        s = Setup(tmp_path, small(), auto=False)
        task = await s.start()
        await settle()
        client = s.net.session()
        bad = await client.request(s.keys.set_reference, b"{not json")
        assert len(bad) == 1 and not bad[0].ok and "invalid scenario" in json.loads(bad[0].payload)["error"]
        other = load_scenario("thesis-4.4").replace(duration_s=5 * DT)
        wrong = await client.request(s.keys.set_reference, other.model_dump_json().encode())
        assert not wrong[0].ok and "3 robots" in json.loads(wrong[0].payload)["error"]
        moved = small(name="moved", formation="ignored", duration_s=1.0).model_dump()
        moved["reference"]["trajectory"]["centre"] = [0.5, 0.0]
        ok = await client.request(s.keys.set_reference, json.dumps(moved).encode())
        assert ok[0].ok and json.loads(ok[0].payload) == {"ok": True, "revision": 2}
        assert [r.revision for r in s.watch.references] == [1, 2]
        now = s.sup.scenario
        assert now.name == "moved" and now.formation == s.keys.formation and now.duration_s == 5 * DT
        assert "reference-changed" in s.watch.kinds()
        s.sup.interrupt()
        await task

    run(main)


def test_realtime_clock_perturbation_plan_and_end(tmp_path: Path) -> None:
    """Mission time runs 20x faster than the loop's: the run's 0.3 s take about 15 ms."""

    async def main() -> None:
        loop = asyncio.get_running_loop()
        start = loop.time()
        p = [Perturbation(t_s=0.2, agent=2, dx_m=0.1, dy_m=0.0)]
        scenario = small(duration_s=0.3, perturbations=p)
        s = Setup(tmp_path, scenario, "realtime", period_s=0.02, monotonic=lambda: 20 * (loop.time() - start))
        task = await s.start()
        s.join_all()
        await until(lambda: bool(s.agents[1].clocks))
        for k in range(16):
            for a in s.agents.values():
                a.state(k, neighbours=tuple(j for j in (1, 2, 3) if j != a.id))
        summary = await task
        assert s.agents[2].perturbs == [Perturb(agent=2, dx=0.1, dy=0.0, t_apply=0.2)]  # sent at once: 0.2 < lead
        pert = [e for e in s.watch.events if e.kind == "perturbation"]
        assert [(e.agents, e.t, e.detail["source"]) for e in pert] == [([2], 0.2, "schedule")]
        seqs = [c.seq for c in s.agents[1].clocks]
        assert seqs == list(range(1, len(seqs) + 1))
        assert summary["runtime"]["stopped"] == "completed" and summary["runtime"]["ticks_recorded"] == 16
        edges = [e for e in s.watch.events if e.kind == "edge-added"]
        assert sorted(tuple(e.agents) for e in edges) == [(1, 2), (1, 3), (2, 3)]
        kinds = [k for k in s.watch.kinds() if k in LIFECYCLE]
        assert kinds[-2:] == ["run-started", "stopped"]

    run(main)
