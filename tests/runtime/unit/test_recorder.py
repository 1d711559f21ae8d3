"""The supervisor's recording: mutual edges, their events, asymmetry, gaps, the runtime summary."""

from __future__ import annotations

import errno
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarm import results
from swarm.core.graph import mutual
from swarm.runtime.protocol.messages import AgentState
from swarm.runtime.recording.recorder import NotWritten, Recorder
from swarm.scenario import Scenario, load_scenario

DT = 0.002


def scenario() -> Scenario:
    return load_scenario("thesis-4.3.1").replace(duration_s=3 * DT, dt_s=DT, perturbations=[])


def state(agent: int, seq: int, tick: int, neighbours: list[int], **extra: Any) -> AgentState:
    return AgentState(
        agent=agent,
        seq=seq,
        tick=tick,
        t=tick * DT,
        x=float(agent),
        y=0.0,
        theta=0.0,
        e_x=0.1 * agent,
        e_y=0.0,
        theta_e=0.0,
        v=0.05,
        omega=0.0,
        input_tick=tick,
        neighbours=neighbours,
        **extra,
    )


def recorded() -> Recorder:
    """Tick 0: 1-2 mutual, 2 lists 3 but 3 lists nobody. Tick 1: 2-3 mutual, 1 alone.
    Agent 1 skips seq 3 and 4; agent 3 never reports tick 2."""
    r = Recorder(scenario(), DT)
    for s in [
        state(1, 1, 0, [2]),
        state(2, 1, 0, [1, 3]),
        state(3, 1, 0, []),
        state(1, 2, 1, []),
        state(2, 2, 1, [3]),
        state(3, 2, 1, [2]),
        state(1, 5, 2, []),
        state(2, 3, 2, [3]),
    ]:
        r.add(s)
    return r


def test_steps_and_grid() -> None:
    r = Recorder(scenario(), DT)
    assert r.steps == 4 and r.q.shape == (4, 3, 3)


def test_mutual_edges_are_what_both_ends_listed() -> None:
    r = recorded()
    assert r.mutual(0).tolist() == [[False, True, False], [True, False, False], [False, False, False]]
    assert (r.mutual(1) == mutual(r.listing(1))).all()
    assert r.mutual(1)[1, 2] and r.mutual(1)[2, 1] and not r.mutual(1)[0].any()


def test_asymmetric_samples_count_only_ticks_with_both_inputs() -> None:
    r = recorded()
    # tick 0: 2 -> 3 one-sided; tick 2: 2 -> 3 listed but 3 sent no input: not counted
    assert r.asymmetric_samples() == 1


def test_complete_gives_edge_events_once() -> None:
    r = recorded()
    assert r.complete(0) == [{"t": 0.0, "kind": "edge-added", "agents": [1, 2]}]
    assert r.complete(0) == []
    assert r.complete(1) == [
        {"t": DT, "kind": "edge-added", "agents": [2, 3]},
        {"t": DT, "kind": "edge-removed", "agents": [1, 2]},
    ]
    assert r.complete(99) == [{"t": 2 * DT, "kind": "edge-removed", "agents": [2, 3]}]  # 3's tick 2 input missing
    assert r.completed == r.steps - 1
    assert [e["kind"] for e in r.events] == ["edge-added", "edge-added", "edge-removed", "edge-removed"]


def test_sequence_gaps_and_runtime_summary() -> None:
    r = recorded()
    rt = r.runtime_summary("completed", {"malformed": 2})
    assert rt["sequence_gaps"] == {"1": 2, "2": 0, "3": 0}
    assert rt["ticks_recorded"] == 3 and rt["ticks_planned"] == 4
    assert rt["samples_missing"] == 1  # agent 3 at tick 2
    assert rt["asymmetric_edge_samples"] == 1
    assert rt["dropped_by_supervisor"] == {"malformed": 2}
    assert rt["stopped"] == "completed" and rt["period_s"] == DT
    assert set(rt["loop"]) == {"1", "2", "3"} and rt["loop"]["1"]["ticks"] == 3


def test_runtime_summary_of_nothing() -> None:
    assert Recorder(scenario(), DT).runtime_summary("interrupted", {}) == {
        "stopped": "interrupted",
        "ticks_recorded": 0,
    }


def test_receive_reports_growing_drops_once() -> None:
    r = Recorder(scenario(), DT)
    assert r.receive(state(1, 1, -1, [])) is None  # a hello: latest only, nothing recorded
    assert r.ticks_recorded == 0 and r.latest[1].tick == -1
    assert r.receive(state(1, 2, 0, [], dropped={"version": 1})) == {"version": 1}
    assert r.receive(state(1, 3, 1, [], dropped={"version": 1})) is None
    assert r.receive(state(1, 4, 2, [], dropped={"version": 1, "malformed": 1})) == {"version": 1, "malformed": 1}
    assert r.ticks_recorded == 3


def test_metrics_message() -> None:
    r = Recorder(scenario(), DT)
    for s in [state(1, 1, 0, [2], dropped={"late": 1}), state(2, 1, 0, [1], loop_period_s=0.02)]:
        r.receive(s)
    m = r.metrics(0, {2, 1}, {"malformed": 3}, "lockstep")
    assert m.alive == [1, 2] and m.edges == [(1, 2)] and m.components == 1
    assert m.dropped == {"malformed": 3, "late": 1}
    assert m.loop_period_s == {"1": 0.0, "2": 0.02}
    assert m.progress == 0.0 and r.metrics(3, [], {}, "lockstep").progress == 1.0


def test_metrics_carry_the_closest_pair_and_the_active_filters() -> None:
    r = Recorder(scenario(), DT)
    for s in [state(1, 1, 0, [2]), state(2, 1, 0, [1], safety_active=True), state(3, 1, 0, [])]:
        r.receive(s)
    m = r.metrics(0, {1, 2, 3}, {}, "lockstep")
    assert (m.min_distance_m, m.min_pair, m.safety_active) == (1.0, [1, 2], [2])  # robots at x = 1, 2, 3
    lone = Recorder(scenario(), DT)
    lone.receive(state(1, 1, 0, []))
    assert (lone.metrics(0, {1}, {}, "lockstep").min_distance_m, lone.metrics(0, {1}, {}, "lockstep").min_pair) == (
        -1.0,
        [],
    )


def test_live_metrics_equal_the_results_metrics_on_a_large_formation() -> None:
    """Above 64 robots the live figures go through pdist and the graph's edges; they agree with
    the dense N x N forms the results use for small formations (up to rounding)."""
    from swarm.core.metrics import formation_index
    from swarm.scenario.demo import lattice_demo

    s = lattice_demo(n=100, duration_s=1.0)
    r = Recorder(s, 0.05)
    rng = np.random.default_rng(5)
    xy = np.array([rb.initial[:2] for rb in s.robots]) + rng.normal(0, 0.01, (100, 2))
    for i in range(100):
        nbrs = [j + 1 for j in range(100) if j != i and np.hypot(*(xy[i] - xy[j])) < 0.6]
        r.receive(AgentState(agent=i + 1, seq=1, tick=0, t=0.0, x=xy[i, 0], y=xy[i, 1], theta=0.0, e_x=0.01 * i,
                             e_y=0.0, theta_e=0.0, input_tick=0, neighbours=nbrs))  # fmt: skip
    m = r.metrics(0, set(range(1, 101)), {}, "realtime")
    l = s.reference.shape.evaluate(np.array([0.0])).l[0]
    dense = np.sum(
        (np.linalg.norm(xy[:, None] - xy[None], axis=-1) - np.linalg.norm(l[:, None] - l[None], axis=-1)) ** 2
    )
    assert abs(m.I - dense) <= 1e-12 * dense
    assert abs(m.I - float(formation_index(xy, l))) <= 1e-12 * dense
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(100) * 1e9
    assert m.min_distance_m == pytest.approx(d.min(), rel=1e-12)
    assert sorted(m.min_pair) == sorted(int(v) + 1 for v in np.unravel_index(np.argmin(d), d.shape))
    assert len(m.edges) == int(np.sum(d < 0.6)) // 2 and m.components >= 1


def test_run_and_files(tmp_path: Path) -> None:
    r = recorded()
    r.complete(99)
    run, present = r.to_run()
    assert run.t.tolist() == [0.0, DT, 2 * DT]
    assert (run.adjacency == mutual(np.stack([r.listing(k) for k in range(3)]))).all()
    assert present.tolist() == [[True, True, True], [True, True, True], [True, True, False]]
    assert run.q[2, 2, 0] == 3.0  # forward-filled from tick 1
    summary = r.write(tmp_path, "lockstep", "completed", {})
    assert summary["runtime"]["ticks_recorded"] == 3
    for name in ("trajectory.csv", "summary.json", "events.jsonl", "neighbours.csv"):
        assert (tmp_path / name).exists(), name
    assert json.loads((tmp_path / "summary.json").read_text())["runtime"]["samples_missing"] == 1
    lines = (tmp_path / "neighbours.csv").read_text().splitlines()
    assert lines[0] == "t,agent,neighbours,cell" and lines[2] == f"{0.0:.9f},2,1 3,"
    assert np.isnan(r.q[3]).all()  # tick 3 never arrived


def test_write_of_nothing(tmp_path: Path) -> None:
    summary = Recorder(scenario(), DT).write(tmp_path, "realtime", "interrupted", {})
    assert summary == {
        "scenario": "thesis-4.3.1",
        "mode": "realtime",
        "runtime": {"stopped": "interrupted", "ticks_recorded": 0},
    }
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_restarted_agent_new_epoch_counts_no_gap() -> None:
    r = Recorder(scenario(), DT)
    r.add(state(1, 500, 0, []))
    r.new_epoch(1)
    r.add(state(1, 1, 1, []))  # its seq starts again
    r.add(state(1, 3, 2, []))
    assert r.seq_gaps == [1, 0, 0]


def test_huge_sequence_numbers_do_not_overflow() -> None:
    r = Recorder(scenario(), DT)
    r.add(state(1, 1, 0, []))
    r.add(state(1, 2**64 - 1, 1, []))
    assert r.runtime_summary("completed", {})["sequence_gaps"]["1"] == 2**64 - 3


def test_resume_is_each_robots_last_recorded_pose() -> None:
    r = Recorder(scenario(), DT)
    r.receive(state(2, 1, -1, []))  # a hello: not a recorded pose
    assert r.resume() == []
    r.receive(state(2, 2, 1, []))
    r.receive(state(2, 3, 0, []))  # late, older: not the last pose
    r.receive(state(1, 1, 0, []))
    assert r.resume() == [(1, 1.0, 0.0, 0.0, 0.0), (2, 2.0, 0.0, 0.0, DT)]


def test_extra_runtime_fields() -> None:
    assert recorded().runtime_summary("degraded", {}, {"lost": [1]})["lost"] == [1]
    assert Recorder(scenario(), DT).runtime_summary("aborted", {}, {"error": "x"}) == {
        "stopped": "aborted",
        "ticks_recorded": 0,
        "error": "x",
    }


def test_full_disk_leaves_whole_files_only(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    r = recorded()
    r.write(tmp_path, "lockstep", "completed", {})
    before = (tmp_path / "summary.json").read_text()

    def full(*args: object, **kw: object) -> None:
        path = Path(str(args[1]))
        path.write_text("t,agent,x\n0.0,1,")  # cut mid-row, then the disk is full
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(results, "write_trajectory_csv", full)
    with pytest.raises(NotWritten) as caught:
        r.write(tmp_path, "lockstep", "degraded", {})
    assert caught.value.errno == errno.ENOSPC and caught.value.summary["runtime"]["stopped"] == "degraded"
    assert (tmp_path / "summary.json").read_text() == before  # the last whole one, not half a new one
    assert (tmp_path / "trajectory.csv").read_text().count("\n") > 3  # the earlier, whole file
    assert not [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
