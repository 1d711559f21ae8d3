"""The supervisor's recording: the Recorder (the results, written at the end) and the stream on disk
as the run goes.

The stream (swarm.runtime.recording.stream) starts with the run: a fresh run clears the directory's
old segments and writes segment 1; a supervisor that adopts a running formation first replays the
segments of the run it continues into its Recorder (swarm.runtime.recording.recovery.replay), then
writes the next one. Every flush_s the counters and the buffer go to disk. At the end the "stopped"
event closes the segment cleanly, and the results are written atomically; a disk that refuses any
of it raises nothing here (the supervisor says so in one log line and a "disk-error" event).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from swarm.runtime.recording.outcome import Presence, outcome
from swarm.runtime.recording.recorder import Recorder
from swarm.runtime.recording.recovery import replay, unsupervised
from swarm.runtime.recording.stream import StreamWriter, clear, last_run, next_segment
from swarm.runtime.supervisor.state import RunState

log = logging.getLogger("swarm.supervisor")


class Archive:
    """The recorder, the stream (None before the run), this supervisor's segment number and, once
    it adopted a run, the stretches of mission time nobody recorded (`unsupervised`,
    swarm.runtime.recording.recovery.unsupervised; an unknown beginning is from_t None)."""

    def __init__(self, state: RunState, out_dir: Path) -> None:
        self.state = state
        self.out_dir = out_dir
        self.recorder = Recorder(state.scenario, state.period_s)
        self.stream: StreamWriter | None = None
        self.segments = 1  # this supervisor's segment of the run's stream
        self.unsupervised: list[dict[str, Any]] = []
        self._counters_written: tuple[dict[str, int], dict[str, int]] | None = None

    def event(self, ev: dict[str, Any]) -> None:
        """An event into the results and the stream."""
        self.recorder.events.append(ev)
        if self.stream is not None:
            self.stream.event(ev)

    def start(self, on_fail: Callable[[str, dict[str, Any]], None]) -> None:
        """Open this supervisor's segment (after replaying the run's earlier ones, if it adopted it),
        with the events so far; on_fail hears once if the stream's disk fails."""
        directory = self.out_dir / "stream"
        adopted_at_t = self.state.adopted_at_t
        own_events, self.recorder.events = self.recorder.events, []
        try:
            if adopted_at_t is None:
                clear(directory)
                number = 1
            else:
                earlier = [s for s in last_run(directory, self.state.keys.formation) if s.stopped is None]
                if earlier:
                    self.unsupervised = unsupervised(replay(earlier, self.recorder), adopted_at_t)
                else:  # the run's beginning is not on disk here: since when nobody recorded is unknown
                    self.unsupervised = [{"from_t": None, "to_t": adopted_at_t, "gap_s": None}]
                number = max(next_segment(directory), 2)
        except OSError as exc:
            log.warning("supervisor: cannot read or clear %s (%s)", directory, exc)
            number = 2 if adopted_at_t is not None else 1
            if adopted_at_t is not None:
                self.unsupervised = [{"from_t": None, "to_t": adopted_at_t, "gap_s": None}]
        self.recorder.events += own_events
        self.segments = number
        self.stream = StreamWriter(directory, number, on_fail=on_fail)
        self.stream.start(self._header())
        for ev in own_events:
            self.stream.event(ev)

    def _header(self) -> dict[str, Any]:
        state = self.state
        return {
            "formation": state.keys.formation,
            "scenario_json": state.scenario.model_dump_json(),
            "mode": state.mode,
            "period_s": state.period_s,
            "run": state.run_id,
            "segment": self.segments,
            "revision": state.revision,
            "adopted_at_t": state.adopted_at_t,
            "violations": [{"condition": v.condition, "message": v.message} for v in state.violations],
        }

    def flush(self, dropped: Mapping[str, int], refused: Mapping[str, int]) -> None:
        """The counters (when they changed) and the buffer to disk."""
        if self.stream is None:
            return
        counters = (dict(dropped), dict(refused))
        if counters != self._counters_written:
            self.stream.counters(*counters)
            self._counters_written = counters
        self.stream.flush()

    def close(self, stop_event: dict[str, Any]) -> None:
        """The "stopped" event, last in the results and the stream; the stream closed."""
        self.event(stop_event)
        if self.stream is not None:
            self.stream.close()

    def kept(self) -> str:
        """What of the recording is on disk (for a message saying the results are not)."""
        return f"the stream, {self.stream.kept()}" if self.stream is not None else "nothing"

    def outcome(self, t: float) -> tuple[str, list[dict[str, Any]]]:
        """How the run ended, as it stands at mission time t (swarm.runtime.recording.outcome), and
        who was lost when."""
        lost = Presence.from_events(self.recorder.events).lost(t)
        return outcome(self.state.requested, self.state.ran_to_end, lost), lost

    def write(
        self, stopped: str, lost: list[dict[str, Any]], dropped: Mapping[str, int], refused: Mapping[str, int]
    ) -> dict[str, Any]:
        """Write the results (trajectory.csv, summary.json, events.jsonl, ...); raises NotWritten."""
        state = self.state
        extra: dict[str, Any] = {"run": state.run_id, "lost": lost, "refused_by_supervisor": dict(refused)}
        extra["segments"] = self.segments
        if state.adopted_at_t is not None:
            extra["adopted_at_t"] = state.adopted_at_t
            extra["unsupervised"] = self.unsupervised
        if state.error:
            extra["error"] = state.error
        if self.stream is not None and self.stream.failed is not None:
            extra["stream_error"] = f"{self.stream.failed}; kept {self.stream.kept()}"
        return self.recorder.write(self.out_dir, state.mode, stopped, dropped, state.violations, extra)


__all__ = ["Archive"]
