"""Faults and hostile input at the supervisor: its trust boundary, refused commands, ticks that
cannot complete, agents that vanish or restart, adoption of a running formation, the stream on
disk, full disks and honest outcomes. All over the in-memory bus, against scripted agents."""

from __future__ import annotations

import asyncio
import errno
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarm import results
from swarm.runtime.protocol.intake import OwnMessages, Refusals, StateIntake
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import AgentState, Clock, Control, Decoder, Reference, StateLog, Tick, encode
from swarm.runtime.recording.outcome import Presence, exit_code, outcome
from swarm.runtime.recording.recovery import recover
from swarm.runtime.recording.stream import StreamWriter, read_frames
from swarm.runtime.supervisor.supervisor import SupervisorError
from swarm.scenario import Scenario
from tests.runtime.unit.supervised import DT, FakeAgent, Setup, has_length, run, settle, small, until

KEYS = Keys("f")


def st(agent: int = 1, seq: int = 1, tick: int = 0, t: float | None = None, **kw: Any) -> AgentState:
    pose = {"x": 0.0, "y": 0.0, "theta": 0.0, "e_x": 0.0, "e_y": 0.0, "theta_e": 0.0}
    return AgentState(agent=agent, seq=seq, tick=tick, t=tick * DT if t is None else t, **{**pose, **kw})


# ---- the trust boundary, alone ----


def test_intake_drops_replays_jumps_and_the_future() -> None:
    intake = StateIntake(KEYS, 3, max_seq_step=100, window_s=2.0)
    key = KEYS.state(1)
    assert intake.take(key, encode(st(seq=5)), now=0.0) is not None
    assert intake.take(key, encode(st(seq=5)), now=0.0) is None  # the same again
    assert intake.take(key, encode(st(seq=3)), now=0.0) is None  # a replay
    assert intake.take(key, encode(st(seq=10**12, t=1e9)), now=0.0) is None  # a hijack attempt
    assert intake.take(key, encode(st(seq=6, tick=1000, t=1e9)), now=0.0) is None  # from the future
    assert intake.take(key, encode(st(seq=6, tick=1, t=-5.0)), now=0.0) is None  # before the mission
    assert intake.take(key, encode(st(seq=6, tick=1)), now=0.0) is not None  # the real next one: not stale
    assert intake.take(key, encode(st(seq=7, tick=3)), now=1.0, last_tick=2) is None  # lockstep: not issued
    assert intake.take(KEYS.state(2), encode(st(seq=7)), now=0.0) is None  # agent 1 on agent 2's key
    assert intake.take(key, b"\xff" * 10, now=0.0) is None
    assert intake.dropped == {
        "duplicate": 1, "stale": 1, "seq_jump": 1, "future": 2, "past": 1, "unknown_sender": 1, "malformed": 1,
    }  # fmt: skip


def test_intake_never_raises_on_huge_values_and_a_new_epoch_restarts_the_sequence() -> None:
    intake = StateIntake(KEYS, 3)
    key = KEYS.state(2)
    assert intake.take(key, encode(st(agent=2, seq=2**64 - 1)), now=0.0) is None
    assert intake.take(key, encode(st(agent=2, seq=1, tick=-2)), now=0.0) is None
    assert intake.dropped == {"seq_range": 1, "tick_range": 1}
    assert intake.take(key, encode(st(agent=2, seq=4000)), now=None) is not None  # no time known yet: no window
    assert intake.take(key, encode(st(agent=2, seq=1)), now=0.0) is None  # restarted? not without a new token
    intake.epoch(2)
    assert intake.take(key, encode(st(agent=2, seq=1)), now=0.0) is not None


def test_own_messages_and_forgeries() -> None:
    own = OwnMessages(KEYS, "run1", keep=2)
    mine = [encode(Clock(seq=i, t=i * 0.05, run="run1")) for i in (1, 2, 3)]
    for p in mine:
        own.sent(KEYS.clock, p)
    assert own.forged(KEYS.clock, mine[2]) is None
    assert own.forged(KEYS.clock, mine[0]) == ("forged-clock", "not issued")  # long gone: cannot be told apart
    assert own.forged(KEYS.clock, encode(Clock(seq=4, t=1e9, run="run1"))) == ("forged-clock", "not issued")
    assert own.forged(KEYS.control, encode(Control(command="stop"))) == ("forged-control", "other run")
    assert own.forged(KEYS.tick, b"junk") == ("forged-tick", "malformed")


def test_refusals_are_rate_limited_with_a_count() -> None:
    r = Refusals(every_s=1.0)
    first = r.note("forged-clock", 10.0, why="other run")
    assert first == {"by": "supervisor", "reason": "forged-clock", "count": 1, "why": "other run"}
    assert all(r.note("forged-clock", 10.0 + i * 1e-4, why="other run") is None for i in range(999))
    assert r.due(10.5) == []
    assert r.due(11.0) == [{"by": "supervisor", "reason": "forged-clock", "count": 999, "why": "other run"}]
    assert r.counts == {"forged-clock": 1000}
    r.note("forged-tick", 11.0)
    assert r.note("forged-tick", 11.1) is None and [d["count"] for d in r.due(11.1, force=True)] == [1]


def test_outcomes_and_exit_codes() -> None:
    lost = [{"agent": 1}]
    assert outcome("completed", True, []) == "completed"
    assert outcome("completed", True, lost) == "degraded"
    assert outcome("completed", False, []) == "aborted"
    assert outcome("aborted", True, []) == "aborted"
    assert outcome("interrupted", False, lost) == "interrupted"
    codes = [exit_code({"runtime": {"stopped": s}}) for s in ("completed", "degraded", "aborted", "interrupted")]
    assert codes == [0, 1, 2, 130]
    assert exit_code({}) == 2 and exit_code({"runtime": {"stopped": "?"}}) == 2


def test_presence_from_events() -> None:
    events = [
        {"t": 0.0, "kind": "agent-left", "agents": [3]},  # before the run: does not count
        {"t": 0.0, "kind": "run-started", "agents": [1, 2, 3]},
        {"t": 1.0, "kind": "agent-left", "agents": [2]},
        {"t": 1.5, "kind": "agent-joined", "agents": [2]},
        {"t": 2.0, "kind": "agent-dropped", "agents": [3]},
        {"t": 9.0, "kind": "stopped", "agents": []},
        {"t": 9.5, "kind": "agent-left", "agents": [1]},  # after the end
    ]
    assert Presence.from_events(events).lost(5.0) == [
        {"agent": 2, "left_t": 1.0, "back_t": 1.5, "gap_s": 0.5},
        {"agent": 3, "left_t": 2.0, "back_t": None, "gap_s": 3.0},
    ]
    adopted = [*events[1:3], {"t": 3.0, "kind": "supervisor-adopted", "agents": [2, 3], "absent": [1]}]
    assert [(x["agent"], x["back_t"]) for x in Presence.from_events(adopted).lost(4.0)] == [(2, 3.0), (1, None)]


# ---- the supervisor: hostile input ----


def recorded_x(out: Path, agent: int) -> np.ndarray:
    cols = results.read_trajectory_csv(out / "trajectory.csv")
    return np.asarray(cols["x"][cols["agent"] == agent])


def logged(bus: Any, keys: Keys, agent: int, state: AgentState) -> None:
    """Lockstep: a state as the supervisor takes it, in a StateLog on the agent's log key."""
    bus.put(keys.log(agent), encode(StateLog(agent=agent, states=[encode(state)])))


def test_replayed_and_forged_states_are_never_recorded(tmp_path: Path) -> None:
    async def main() -> dict[str, Any]:
        s = Setup(tmp_path, small(), auto=False)
        task = await s.start()
        s.join_all()
        a1, a2, a3 = s.agents.values()
        for k in range(s.sup.mission.steps + 2):
            await until(has_length(a1.ticks, k + 1))
            for a in (a1, a2, a3):
                a.state(k)
            if k == 2:
                forged = st(agent=1, seq=2, tick=0, x=99.0)  # agent 1's tick-0 state again, falsified
                logged(s.agents[2].bus, s.keys, 1, forged)
                hijack = st(agent=2, seq=10**12, tick=1, t=1e9, x=99.0)
                logged(s.agents[2].bus, s.keys, 2, hijack)
                logged(s.agents[2].bus, s.keys, 2, st(agent=2, seq=2**64 - 1, tick=1, x=99.0))
        return await task

    summary = run(main)
    assert summary["runtime"]["stopped"] == "completed"
    assert summary["runtime"]["dropped_by_supervisor"] == {"stale": 1, "seq_jump": 1, "seq_range": 1}
    assert (recorded_x(tmp_path, 1) == 1.0).all() and (recorded_x(tmp_path, 2) == 2.0).all()


def test_forged_commands_are_refused_as_events(tmp_path: Path) -> None:
    async def main() -> tuple[Setup, dict[str, Any]]:
        s = Setup(tmp_path, small(), auto=False, flush_s=0.01)
        task = await s.start()
        s.join_all()
        for a in s.agents.values():
            a.run = s.sup.run_id
        await until(lambda: len(s.agents[1].ticks) == 1)
        other = s.net.session()
        other.put(s.keys.control, encode(Control(command="stop", reason="forged")))
        for i in range(1000):
            other.put(s.keys.clock, encode(Clock(seq=i, t=1e9, run=s.sup.run_id)))
        other.put(s.keys.tick, encode(Tick(k=5, t=5 * DT, run="someone-else")))
        await settle()
        await asyncio.sleep(0.03)  # held refusals go out a second after the last event, or at the end
        for k in range(s.sup.mission.steps + 2):
            await until(has_length(s.agents[1].ticks, k + 1))
            for a in s.agents.values():
                a.state(k)
        return s, await task

    s, summary = run(main)
    refused = [e for e in s.watch.events if e.kind == "refused"]
    by_reason: dict[str, int] = {}
    for e in refused:
        assert e.detail["by"] == "supervisor"
        by_reason[e.detail["reason"]] = by_reason.get(e.detail["reason"], 0) + e.detail["count"]
    assert by_reason == {"forged-control": 1, "forged-clock": 1000, "forged-tick": 1}
    assert len(refused) <= 5  # a flood of forgeries is not a flood of events
    assert summary["runtime"]["refused_by_supervisor"] == by_reason
    assert summary["runtime"]["stopped"] == "completed"
    assert [t.k for t in s.agents[1].ticks] == list(range(s.sup.mission.steps + 2))  # the forged tick: no effect
    written = [json.loads(x) for x in (tmp_path / "events.jsonl").read_text().splitlines()]
    assert sum(e["count"] for e in written if e["kind"] == "refused") == 1002


def test_the_run_id_is_in_everything_the_supervisor_sends(tmp_path: Path) -> None:
    async def main() -> Setup:
        s = Setup(tmp_path, small())
        task = await s.start()
        s.join_all()
        await task
        return s

    s = run(main)
    run_id = s.sup.run_id
    assert len(run_id) == 16 and Setup(tmp_path, small()).sup.run_id != run_id
    assert s.watch.references[0].run == run_id
    assert {t.run for t in s.agents[1].ticks} == {run_id}
    assert s.agents[1].stopped is not None and s.agents[1].stopped.run == run_id


# ---- ticks that cannot complete, agents that vanish or come back ----


def test_a_silent_agent_is_dropped_from_the_barrier_and_the_run_is_degraded(tmp_path: Path) -> None:
    async def main() -> tuple[Setup, dict[str, Any]]:
        s = Setup(tmp_path, small(), auto=False, tick_timeout_s=0.05)
        task = await s.start()
        s.join_all()
        a1, a2, a3 = s.agents.values()
        for k in range(s.sup.mission.steps + 2):
            await until(has_length(a1.ticks, k + 1))
            a1.state(k)
            a2.state(k)
            if k < 1 or k >= 4:  # agent 3 is live but silent from tick 1, heard again from tick 4
                a3.state(k)
        return s, await task

    s, summary = run(main)
    rt = summary["runtime"]
    assert rt["stopped"] == "degraded" and exit_code(summary) == 1
    assert rt["lost"] == [{"agent": 3, "left_t": DT, "back_t": 4 * DT, "gap_s": pytest.approx(3 * DT)}]
    kinds = [(e.kind, e.agents) for e in s.watch.events if e.kind in ("agent-dropped", "agent-resumed")]
    assert kinds == [("agent-dropped", [3]), ("agent-resumed", [3])]


def test_a_tick_nobody_reports_aborts_with_a_clear_error(tmp_path: Path) -> None:
    async def main() -> None:
        s = Setup(tmp_path, small(), auto=False, tick_timeout_s=0.02)
        task = await s.start()
        s.join_all()
        with pytest.raises(SupervisorError, match=r"no agent reported tick 0 within 0.02 s") as caught:
            await task
        assert caught.value.summary is not None and caught.value.summary["runtime"]["stopped"] == "aborted"
        assert exit_code(caught.value.summary) == 2

    run(main)
    assert json.loads((tmp_path / "summary.json").read_text())["runtime"]["stopped"] == "aborted"


def test_agents_that_never_join_abort_the_run(tmp_path: Path) -> None:
    async def main() -> None:
        s = Setup(tmp_path, small(), join_timeout_s=0.05)
        task = await s.start()
        with pytest.raises(SupervisorError) as caught:
            await task
        summary = caught.value.summary
        assert summary is not None and summary["runtime"]["stopped"] == "aborted"
        assert "did not join" in summary["runtime"]["error"]

    run(main)


def test_a_restarted_agent_is_back_with_a_new_sequence_and_resumes_where_its_robot_was(tmp_path: Path) -> None:
    async def main() -> tuple[Setup, dict[str, Any], Reference]:
        s = Setup(tmp_path, small(), auto=False)
        task = await s.start()
        s.join_all()
        a1, a2, a3 = s.agents.values()
        resume: Reference | None = None
        for k in range(s.sup.mission.steps + 2):
            await until(has_length(a1.ticks, k + 1))
            if k == 2:
                a2.leave()  # killed
                await settle()
                replies = await s.net.session().request(s.keys.reference)
                resume = Decoder(Reference).decode(replies[0].payload)
                a2.seq = 0  # the restarted agent counts from 1 again
                a2.join()
            for a in (a1, a2, a3):
                a.state(k)
        assert resume is not None
        return s, await task, resume

    s, summary, ref = run(main)
    assert ref.resume == [(1, 1.0, 0.0, 0.0, DT), (2, 2.0, 0.0, 0.0, DT), (3, 3.0, 0.0, 0.0, DT)]
    assert ref.alive == [1, 3] and ref.run == s.sup.run_id
    rt = summary["runtime"]
    assert rt["stopped"] == "degraded" and rt["samples_missing"] == 0
    assert rt["lost"] == [{"agent": 2, "left_t": 2 * DT, "back_t": 2 * DT, "gap_s": 0.0}]
    assert rt["dropped_by_supervisor"] == {} and rt["sequence_gaps"]["2"] == 0


# ---- realtime: silence, adoption ----


def fast_clock() -> Any:
    """Mission time 20x faster than the loop's: a second of it takes 50 ms."""
    loop = asyncio.get_running_loop()
    start = loop.time()
    return lambda: 20 * (loop.time() - start)


async def publish(agents: list[FakeAgent], mission: Any, stop: asyncio.Event, revision: int = 1) -> None:
    """Scripted realtime agents: every 20 ms of mission time, each publishes its state (tick, t)."""
    while not stop.is_set():
        k = int(mission() / 0.02)
        for a in agents:
            nbrs = tuple(j.id for j in agents if j is not a)
            a.state(k, nbrs, t=k * 0.02, ref_revision=revision)
        await asyncio.sleep(0.001)


async def realtime_run(tmp_path: Path, duration_s: float) -> tuple[Setup, asyncio.Future[dict[str, Any]]]:
    """A realtime run of three scripted agents on the fast clock, started, joined, its clock ready."""
    s = Setup(
        tmp_path,
        small(duration_s=duration_s),
        "realtime",
        period_s=0.02,
        monotonic=fast_clock(),
        adopt_window_s=0,
        flush_s=0.005,
    )
    task = await s.start()
    s.join_all()
    await until(lambda: s.sup.t0 is not None)
    return s, task


def test_realtime_silent_agent_is_lost_until_heard(tmp_path: Path) -> None:
    async def main() -> tuple[Setup, dict[str, Any]]:
        s, task = await realtime_run(tmp_path, 3.0)
        stop = asyncio.Event()
        talk = asyncio.ensure_future(publish([s.agents[1], s.agents[2]], s.sup.mission_time, stop))
        three = asyncio.ensure_future(publish([s.agents[3]], s.sup.mission_time, stop))
        await until(lambda: s.sup.mission_time() > 0.5)
        three.cancel()  # agent 3 goes quiet, its token stays
        await until(lambda: "agent-dropped" in s.watch.kinds())
        three = asyncio.ensure_future(publish([s.agents[3]], s.sup.mission_time, stop))
        summary = await task
        stop.set()
        await asyncio.gather(talk, three)
        return s, summary

    s, summary = run(main)
    rt = summary["runtime"]
    assert rt["stopped"] == "degraded"
    [lost] = rt["lost"]
    assert lost["agent"] == 3 and lost["back_t"] is not None and lost["gap_s"] > 1.0


def test_a_backlog_delivered_late_is_no_absence(tmp_path: Path) -> None:
    """Agent 3's states come 1 s late (a router stalled on a dead link, a host short of CPU), then
    stop coming and it is dropped as silent; then the rest of them arrive. The absence is measured
    in the states' own times: one tick, never ending before it began, the backlog recorded. (It was
    dropped at the last arrival and back at the backlog's first state, a second earlier.)"""
    lag_s = 1.0

    async def late(agent: FakeAgent, mission: Any, first: list[int], stop: asyncio.Event) -> None:
        k = first[0]
        while not stop.is_set():
            while k * 0.02 <= mission() - lag_s:
                agent.state(k, (1, 2), t=k * 0.02, ref_revision=1)
                k += 1
            first[0] = k
            await asyncio.sleep(0.001)

    async def main() -> tuple[Setup, dict[str, Any]]:
        s, task = await realtime_run(tmp_path, 4.0)
        stop = asyncio.Event()
        talk = asyncio.ensure_future(publish([s.agents[1], s.agents[2]], s.sup.mission_time, stop))
        next_k = [0]
        three = asyncio.ensure_future(late(s.agents[3], s.sup.mission_time, next_k, stop))
        await until(lambda: s.sup.mission_time() > 1.5)
        three.cancel()  # nothing more arrives for a while
        await until(lambda: "agent-dropped" in s.watch.kinds())
        three = asyncio.ensure_future(late(s.agents[3], s.sup.mission_time, next_k, stop))  # the backlog, then on
        summary = await task
        stop.set()
        await asyncio.gather(talk, three)
        return s, summary

    s, summary = run(main)
    [lost] = summary["runtime"]["lost"]
    assert lost["agent"] == 3 and lost["back_t"] is not None
    assert 0.0 < lost["back_t"] - lost["left_t"] <= 2 * 0.02 + 1e-9, lost  # the stretch with no state
    assert s.sup.recorder.last_tick[2] > 0  # its states were recorded


def earlier_segment(out: Path, scenario: Scenario, ticks: range) -> None:
    """What a supervisor that died left: segment 1 of the run, no "stopped"."""
    w = StreamWriter(out / "stream", 1)
    header: dict[str, Any] = {"formation": scenario.formation, "scenario_json": scenario.model_dump_json()}
    header |= {
        "mode": "realtime",
        "period_s": 0.02,
        "run": "dead",
        "segment": 1,
        "revision": 2,
        "adopted_at_t": None,
        "violations": [],
    }
    w.start(header)
    w.event({"t": 0.0, "kind": "run-started", "agents": [1, 2, 3]})
    for k in ticks:
        for a in (1, 2, 3):
            w.state(encode(st(agent=a, seq=k + 1, tick=k, t=k * 0.02, x=float(a), input_tick=k)), k * 0.02)
    w.close()


def test_a_new_supervisor_adopts_a_running_formation(tmp_path: Path) -> None:
    scenario = small(duration_s=7.0)
    earlier_segment(tmp_path, scenario, range(100))

    async def main() -> tuple[Setup, dict[str, Any], float]:
        clock = fast_clock()
        offset = 5.0  # the formation has been running for 5 s of mission time
        s = Setup(tmp_path, scenario, "realtime", period_s=0.02, monotonic=clock, flush_s=0.01)
        for a in s.agents.values():
            a.join(hello=False)
            a.seq = 5000
        stop = asyncio.Event()
        talk = asyncio.ensure_future(publish(list(s.agents.values()), lambda: clock() + offset, stop, revision=3))
        task = asyncio.ensure_future(s.sup.run())
        await until(lambda: "supervisor-adopted" in s.watch.kinds())
        at = s.sup.mission_time() - (clock() + offset)
        summary = await task
        stop.set()
        await talk
        return s, summary, at

    s, summary, skew = run(main)
    assert abs(skew) < 0.1  # mission time continues from the agents' states
    rt = summary["runtime"]
    assert rt["stopped"] == "completed" and rt["segments"] == 2 and 5.0 <= rt["adopted_at_t"] < 6.5
    assert rt["lost"] == [] and rt["dropped_by_supervisor"] == {}
    ref = s.watch.references[-1]
    assert ref.revision == 4 and ref.run == s.sup.run_id  # the agents adopt it, and with it the run id
    adopted = next(e for e in s.watch.events if e.kind == "supervisor-adopted")
    assert adopted.agents == [1, 2, 3] and adopted.detail["absent"] == [] and adopted.detail["segment"] == 2
    clocks = s.agents[1].clocks
    assert clocks and clocks[0].t >= 5.0 and {c.run for c in clocks} == {s.sup.run_id}
    assert "run-started" not in s.watch.kinds()
    assert not np.isnan(s.sup.recorder.q[:100]).any()  # segment 1 is in the recording
    after = int(rt["adopted_at_t"] / 0.02) + 1
    assert s.sup.recorder.present()[after:].any()  # and the states since the adoption
    assert (tmp_path / "stream" / "segment-2.msgpack").exists()
    # Nobody recorded from the dead supervisor's last state (tick 99) to the adoption: said so.
    [gap] = rt["unsupervised"]
    assert gap["from_t"] == pytest.approx(99 * 0.02) and gap["to_t"] == rt["adopted_at_t"]
    assert gap["gap_s"] == pytest.approx(rt["adopted_at_t"] - 99 * 0.02, abs=1e-5)
    again = recover(tmp_path)["runtime"]
    assert again["stopped"] == "completed" and again["unsupervised"] == rt["unsupervised"]  # the stream says the same


def test_a_formation_adopted_past_its_mission_end_is_stopped_and_not_completed(tmp_path: Path) -> None:
    scenario = small(duration_s=3.0)
    earlier_segment(tmp_path, scenario, range(100))

    async def main() -> tuple[Setup, dict[str, Any], float]:
        clock = fast_clock()
        s = Setup(tmp_path, scenario, "realtime", period_s=0.02, monotonic=clock, flush_s=0.01)
        for a in s.agents.values():
            a.join(hello=False)
            a.seq = 5000
        stop = asyncio.Event()
        talk = asyncio.ensure_future(publish(list(s.agents.values()), lambda: clock() + 4.0, stop, revision=3))
        began = clock()
        with pytest.raises(SupervisorError, match="past the end of its mission") as caught:
            await s.sup.run()
        stop.set()
        await talk
        assert caught.value.summary is not None
        return s, caught.value.summary, clock() - began

    s, summary, took = run(main)
    rt = summary["runtime"]
    assert rt["stopped"] == "aborted" and "not supervised" in rt["error"] and rt["segments"] == 2
    assert rt["adopted_at_t"] > 3.0 and rt["unsupervised"][0]["from_t"] == pytest.approx(99 * 0.02)
    # Stopped with the new run's id, once the agents had a chance to take its reference (these
    # scripted ones never do: the wait is bounded).
    stops = {a.stopped.run for a in s.agents.values() if a.stopped is not None}
    # The wait is 1 s of mission time; writing the results comes on top, in wall time x 20 here:
    # it took 6.8 s with a load average of 14 (two test runs and a compare beside it).
    assert stops == {s.sup.run_id} and took < 12.0


def test_adoption_is_not_triggered_by_one_forged_state(tmp_path: Path) -> None:
    async def main() -> dict[str, Any]:
        s = Setup(tmp_path, small(), "realtime", period_s=0.02, adopt_window_s=0.03, join_timeout_s=0.06)
        s.agents[1].join(hello=False)
        s.agents[1].state(50, t=1.0)
        with pytest.raises(SupervisorError, match="did not join") as caught:
            await s.sup.run()
        assert caught.value.summary is not None
        return caught.value.summary

    summary = run(main)
    assert summary["runtime"]["stopped"] == "aborted" and "adopted_at_t" not in summary["runtime"]


# ---- the recording on disk ----


def test_the_recording_is_on_disk_while_the_run_goes(tmp_path: Path) -> None:
    """A supervisor killed with -9: what it streamed is on disk, and recover() makes results of it."""
    copy = tmp_path / "copy"

    async def main() -> None:
        clock = fast_clock()
        s = Setup(tmp_path / "out", small(duration_s=3.0), "realtime", period_s=0.02, monotonic=clock, flush_s=0.005)
        task = await s.start()
        s.join_all()
        await until(lambda: s.sup.t0 is not None)
        stop = asyncio.Event()
        talk = asyncio.ensure_future(publish(list(s.agents.values()), s.sup.mission_time, stop))
        await until(lambda: s.sup.mission_time() > 1.5)
        await asyncio.sleep(0.01)  # a flush
        shutil.copytree(tmp_path / "out", copy)  # the disk as a kill -9 would leave it
        s.sup.interrupt()
        await task
        stop.set()
        await talk

    run(main)
    assert not (copy / "summary.json").exists()
    summary = recover(copy)
    rt = summary["runtime"]
    assert rt["stopped"] == "aborted" and rt["reason"] == "supervisor died" and exit_code(summary) == 2
    assert rt["ticks_recorded"] >= 60  # the states up to the copy, about 1.5 s of 20 ms ticks
    assert results.read_trajectory_csv(copy / "trajectory.csv")["t"].size >= 3 * 10  # (a loaded machine skips ticks)


def test_a_full_disk_while_streaming_costs_the_stream_not_the_run(tmp_path: Path, monkeypatch: Any) -> None:
    def full(self: StreamWriter, data: bytes) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    async def main() -> tuple[Setup, dict[str, Any]]:
        s = Setup(tmp_path, small())
        task = await s.start()
        monkeypatch.setattr(StreamWriter, "_write", full)
        s.join_all()
        return s, await task

    s, summary = run(main)
    rt = summary["runtime"]
    assert rt["stopped"] == "completed" and "No space left on device (ENOSPC)" in rt["stream_error"]
    [ev] = [e for e in s.watch.events if e.kind == "disk-error"]
    assert ev.detail["what"] == "stream" and ev.detail["kept"].startswith("0 frames")
    assert json.loads((tmp_path / "summary.json").read_text())["runtime"]["ticks_recorded"] == 6


def test_a_full_disk_at_the_end_is_one_line_and_an_event(tmp_path: Path, monkeypatch: Any) -> None:
    def full(*args: object, **kw: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    async def main() -> tuple[Setup, dict[str, Any]]:
        s = Setup(tmp_path, small())
        task = await s.start()
        s.join_all()
        monkeypatch.setattr(results, "write_trajectory_csv", full)
        return s, await task

    s, summary = run(main)
    assert summary["runtime"]["stopped"] == "completed"
    assert "No space left on device" in summary["runtime"]["write_error"]
    [ev] = [e for e in s.watch.events if e.kind == "disk-error"]
    assert ev.detail["what"] == "results" and "segment-1.msgpack" in ev.detail["kept"]
    assert not (tmp_path / "summary.json").exists()
    monkeypatch.undo()  # space again
    frames = [k for k, _ in read_frames(tmp_path / "stream" / "segment-1.msgpack")]
    assert frames.count("S") == 3 * 7  # every state of ticks 0 .. 6 (the hellos came before the stream)
    assert recover(tmp_path)["runtime"]["stopped"] == "completed"
