"""The recording stream on disk: frames, flushes, a full disk, segments of a run, recovery."""

from __future__ import annotations

import errno
import json
from pathlib import Path
from typing import Any

import pytest

from swarm.results import read_trajectory_csv
from swarm.runtime.protocol.messages import AgentState, encode
from swarm.runtime.recording.recovery import RecoveryError, recover, replay
from swarm.runtime.recording.stream import StreamWriter, clear, last_run, next_segment, read_frames, read_segment
from swarm.scenario import Scenario, load_scenario

DT = 0.002


def scenario() -> Scenario:
    return load_scenario("thesis-4.3.1").replace(duration_s=4 * DT, dt_s=DT, perturbations=[])


def header(segment: int = 1, adopted_at_t: float | None = None, formation: str = "f") -> dict[str, Any]:
    s = scenario().replace(formation=formation)
    return {
        "formation": formation,
        "scenario_json": s.model_dump_json(),
        "mode": "lockstep",
        "period_s": DT,
        "run": f"run{segment}",
        "segment": segment,
        "revision": segment,
        "adopted_at_t": adopted_at_t,
        "violations": [{"condition": "c", "message": "m"}],
    }


def state(agent: int, seq: int, tick: int) -> bytes:
    msg = AgentState(
        agent=agent, seq=seq, tick=tick, t=tick * DT, x=float(agent), y=0.1 * tick, theta=0.0,
        e_x=0.0, e_y=0.0, theta_e=0.0, input_tick=tick, neighbours=[j for j in (1, 2, 3) if j != agent],
    )  # fmt: skip
    return encode(msg)


def write_segment(directory: Path, number: int, ticks: range, *, stopped: str | None = None, **kw: Any) -> StreamWriter:
    w = StreamWriter(directory, number)
    w.start(header(number, **kw))
    w.event({"t": ticks[0] * DT, "kind": "run-started" if number == 1 else "supervisor-adopted", "agents": [1, 2, 3]})
    for k in ticks:
        for a in (1, 2, 3):
            w.state(state(a, k + 1, k), k * DT)
    w.counters({"stale": number}, {"forged-clock": 1})
    if stopped is not None:
        w.event({"t": ticks[-1] * DT, "kind": "stopped", "agents": [], "reason": stopped})
    w.close()
    return w


def test_frames_are_buffered_until_a_flush(tmp_path: Path) -> None:
    w = StreamWriter(tmp_path / "stream", 1)
    w.event({"t": 0.0, "kind": "ready"})  # before start: kept, written after the header
    w.start(header())
    w.state(state(1, 1, 0), 0.0)
    assert [k for k, _ in read_frames(w.path)] == ["H", "E"]  # the state waits for a flush
    w.flush()
    assert [k for k, _ in read_frames(w.path)] == ["H", "E", "S"]
    assert w.frames_written == 3 and w.t_written == 0.0 and "3 frames" in w.kept()
    w.close()


def test_a_full_buffer_flushes_by_itself(tmp_path: Path) -> None:
    w = StreamWriter(tmp_path, 1, max_buffer=1000)
    w.start(header())
    for k in range(10):
        w.state(state(1, k + 1, k), k * DT)
    assert len(list(read_frames(w.path))) > 1
    w.close()


def test_a_frame_cut_by_a_kill_is_left_out(tmp_path: Path) -> None:
    w = write_segment(tmp_path, 1, range(3))
    data = w.path.read_bytes()
    w.path.write_bytes(data[:-7])
    seg = read_segment(1, w.path)
    assert seg is not None and seg.header["run"] == "run1"
    assert [k for k, _ in seg.frames].count("S") == 9 and seg.frames[-1][0] == "S"  # the counters frame was cut
    w.path.write_bytes(data[:3])  # not even a header
    assert read_segment(1, w.path) is None


def test_full_disk_stops_the_stream_once_and_says_what_was_kept(tmp_path: Path) -> None:
    failures: list[tuple[str, dict[str, Any]]] = []
    w = StreamWriter(tmp_path, 1, on_fail=lambda msg, detail: failures.append((msg, detail)))
    w.start(header())
    w.state(state(1, 1, 0), 0.0)
    w.flush()

    def full(data: bytes) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    w._write = full  # type: ignore[method-assign]
    w.state(state(1, 2, 1), DT)
    w.flush()
    w.state(state(1, 3, 2), 2 * DT)  # ignored from now on
    w.flush()
    w.close()
    assert len(failures) == 1
    msg, detail = failures[0]
    assert "No space left on device (ENOSPC)" in msg and "the run goes on" in msg
    assert detail["errno"] == "ENOSPC" and detail["kept"].startswith("2 frames") and "t = 0.000 s" in detail["kept"]
    assert [k for k, _ in read_frames(w.path)] == ["H", "S"]


def test_a_stream_that_cannot_be_created_fails_quietly(tmp_path: Path) -> None:
    (tmp_path / "stream").write_text("a file where the directory should be")
    failures: list[str] = []
    w = StreamWriter(tmp_path / "stream", 1, on_fail=lambda msg, detail: failures.append(msg))
    w.start(header())
    w.state(state(1, 1, 0), 0.0)
    w.close()
    assert len(failures) == 1 and w.failed is not None


def test_last_run_follows_adoptions_and_starts_again_after_a_clean_end(tmp_path: Path) -> None:
    write_segment(tmp_path, 1, range(2), stopped="completed")  # an earlier run, ended cleanly
    write_segment(tmp_path, 2, range(2))  # a new run, its supervisor died
    write_segment(tmp_path, 3, range(2, 4), adopted_at_t=2 * DT)  # adopted
    assert [s.number for s in last_run(tmp_path)] == [2, 3]
    write_segment(tmp_path, 4, range(2), formation="other")
    assert [s.number for s in last_run(tmp_path)] == [4]
    assert [s.number for s in last_run(tmp_path, "f")] == [2, 3]
    assert next_segment(tmp_path) == 5
    clear(tmp_path)
    assert next_segment(tmp_path) == 1 and last_run(tmp_path) == []


def test_replay_rebuilds_the_recording(tmp_path: Path) -> None:
    write_segment(tmp_path, 1, range(2))
    write_segment(tmp_path, 2, range(2, 5), adopted_at_t=2 * DT)
    r = replay(last_run(tmp_path))
    assert r.recorder.ticks_recorded == 5 and r.recorder.present().all()
    assert r.dropped == {"stale": 3} and r.refused == {"forged-clock": 2} and r.stopped is None


def test_recover_writes_an_aborted_run(tmp_path: Path) -> None:
    write_segment(tmp_path / "stream", 1, range(3))
    summary = recover(tmp_path)
    rt = summary["runtime"]
    assert rt["stopped"] == "aborted" and rt["reason"] == "supervisor died" and rt["recovered"]
    assert rt["ticks_recorded"] == 3 and rt["segments"] == 1 and rt["lost"] == []
    assert rt["dropped_by_supervisor"] == {"stale": 1} and rt["refused_by_supervisor"] == {"forged-clock": 1}
    assert summary["violations"] == [{"condition": "c", "message": "m"}]
    assert json.loads((tmp_path / "summary.json").read_text())["runtime"] == json.loads(json.dumps(rt))
    cols = read_trajectory_csv(tmp_path / "trajectory.csv")
    assert cols["t"].size == 9 and cols["y"].max() == pytest.approx(0.2)
    events = [json.loads(x) for x in (tmp_path / "events.jsonl").read_text().splitlines()]
    assert events[-1]["kind"] == "stopped" and events[-1]["reason"] == "aborted"
    assert any(e["kind"] == "edge-added" for e in events)  # recomputed from the states


def test_recover_keeps_the_outcome_of_a_clean_end(tmp_path: Path) -> None:
    write_segment(tmp_path / "stream", 1, range(2))
    write_segment(tmp_path / "stream", 2, range(2, 5), stopped="completed", adopted_at_t=2 * DT)
    rt = recover(tmp_path)["runtime"]
    assert rt["stopped"] == "completed" and "reason" not in rt
    assert rt["segments"] == 2 and rt["adopted_at_t"] == 2 * DT


def test_recover_without_a_stream(tmp_path: Path) -> None:
    with pytest.raises(RecoveryError, match="no recording stream"):
        recover(tmp_path)
