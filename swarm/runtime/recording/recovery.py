"""A recording rebuilt from its stream on disk (swarm/runtime/recording/stream.py).

`recover(out_dir)` (the CLI's `swarm recover OUT`) replays the latest run's segments into a
Recorder and writes the results format, as the supervisor would have: a stream that ends with the
supervisor's "stopped" event keeps that outcome; one that does not (a supervisor killed, or out of
power) is "aborted", reason "supervisor died". `replay` is also how a supervisor that adopts a
running formation takes over the recording of the segments before its own.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarm.exceptions import SwarmError
from swarm.runtime.protocol.messages import AgentState, Decoder, Dropped
from swarm.runtime.recording.outcome import Presence
from swarm.runtime.recording.recorder import Recorder
from swarm.runtime.recording.stream import Segment, last_run
from swarm.scenario import parse_scenario_json
from swarm.scenario.conditions import Violation

_STATE = Decoder(AgentState)
_EPOCHS = ("agent-joined", "agent-left")


class RecoveryError(SwarmError):
    """Nothing to recover from (no stream, or no readable segment)."""


@dataclass
class Replayed:
    recorder: Recorder
    segments: list[Segment]
    dropped: Counter[str] = field(default_factory=Counter)
    refused: Counter[str] = field(default_factory=Counter)
    bad_frames: int = 0
    last_t: list[float | None] = field(default_factory=list)  # per segment: its last state's mission time

    @property
    def header(self) -> dict[str, Any]:
        return self.segments[0].header

    @property
    def stopped(self) -> str | None:
        """The outcome its last supervisor wrote, if it ended cleanly."""
        return self.segments[-1].stopped


def replay(segments: list[Segment], recorder: Recorder | None = None) -> Replayed:
    """Feed segments, in order, into `recorder` (default: a new one of the first header's scenario)."""
    if not segments:
        raise RecoveryError("no segment to replay")
    first = segments[0].header
    if recorder is None:
        scenario = parse_scenario_json(first["scenario_json"], source="stream header")
        recorder = Recorder(scenario, float(first["period_s"]))
    out = Replayed(recorder, segments)
    for seg in segments:
        counters: dict[str, Any] = {}
        last_t: float | None = None
        for kind, payload in seg.frames:
            try:
                if kind == "S":
                    s = _STATE.decode(payload)
                    recorder.receive(s)
                    last_t = s.t if last_t is None else max(last_t, s.t)
                elif kind == "E":
                    ev = json.loads(payload)
                    recorder.events.append(ev)
                    if ev.get("kind") in _EPOCHS:
                        for a in ev.get("agents", ()):
                            recorder.new_epoch(int(a))
                elif kind == "R":
                    recorder.retune(parse_scenario_json(json.loads(payload)["scenario_json"], source="stream"))
                elif kind == "C":
                    counters = json.loads(payload)
            except (Dropped, ValueError, KeyError, TypeError, SwarmError):
                out.bad_frames += 1
        out.dropped.update(counters.get("dropped", {}))
        out.refused.update(counters.get("refused", {}))
        out.last_t.append(last_t)
    return out


def unsupervised(r: Replayed, adopted_at_t: float | None = None) -> list[dict[str, Any]]:
    """runtime["unsupervised"]: the stretches of mission time no supervisor recorded, one per
    adoption: from the last state on disk of a segment to the adoption that starts the next one
    (from_t None if that segment holds no state). `adopted_at_t`: an adoption after the segments
    replayed (the supervisor that replays them)."""
    starts = [seg.header.get("adopted_at_t") for seg in r.segments[1:]] + [adopted_at_t]
    gaps = []
    for last, start in zip(r.last_t, starts, strict=True):
        if start is None:
            continue
        to_t = float(start)
        gap = None if last is None else round(max(0.0, to_t - last), 6)
        gaps.append({"from_t": last, "to_t": to_t, "gap_s": gap})
    return gaps


def recover(out_dir: Path) -> dict[str, Any]:
    """Rebuild the latest run recorded in out_dir/stream and write its results into out_dir
    (trajectory.csv, events.jsonl, neighbours.csv, scenario.json, summary.json); return the summary.
    Raises RecoveryError if there is no stream, OSError if the results cannot be written."""
    segments = last_run(out_dir / "stream")
    if not segments:
        raise RecoveryError(f"{out_dir} holds no recording stream (stream/segment-*.msgpack) to recover a run from")
    r = replay(segments)
    rec = r.recorder
    rec.complete(rec.ticks_recorded - 1)  # edges as recorded (none made up past the last state)
    end_t = max(rec.ticks_recorded - 1, 0) * rec.period_s
    lost = Presence.from_events(rec.events).lost(end_t)
    stopped = r.stopped
    extra: dict[str, Any] = {"lost": lost, "refused_by_supervisor": dict(r.refused), "recovered": True}
    if stopped is None:
        stopped = "aborted"
        extra["reason"] = "supervisor died"
        rec.events.append({"t": end_t, "kind": "stopped", "agents": [], "reason": stopped, "detail": "supervisor died"})
    rec.events.sort(key=lambda ev: float(ev.get("t", 0.0)))
    extra["segments"] = len(segments)
    if len(segments) > 1:
        extra["unsupervised"] = unsupervised(r)
    adopted = [s.header["adopted_at_t"] for s in segments if s.header.get("adopted_at_t") is not None]
    if adopted:
        extra["adopted_at_t"] = adopted[-1]
    if r.bad_frames:
        extra["unreadable_frames"] = r.bad_frames
    violations = [Violation(str(v["condition"]), str(v["message"])) for v in r.header.get("violations", [])]
    return rec.write(out_dir, str(r.header.get("mode", "lockstep")), stopped, r.dropped, violations, extra)


__all__ = ["RecoveryError", "Replayed", "recover", "replay", "unsupervised"]
