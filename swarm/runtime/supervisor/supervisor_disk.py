"""The supervisor's recording on disk: the stream as the run goes, the results at its end.

The stream (swarm.runtime.recording.stream) starts with the run: a fresh run clears the directory's old
segments and writes segment 1; a supervisor that adopts a running formation first replays the
segments of the run it continues into its Recorder (swarm.runtime.recording.recovery.replay), then writes
the next one. Every flush_s the held refusals go out as events and the buffer and counters to disk.
At the end: the outcome (swarm.runtime.recording.outcome), Control(stop) with it, the "stopped" event that
closes the segment cleanly, and the results written atomically; a disk that refuses any of it costs
one log line and a "disk-error" event saying what was kept, never the run or a traceback.
"""

from __future__ import annotations

import logging
from typing import Any

from swarm.runtime.protocol.messages import Control, Event
from swarm.runtime.protocol.messages import encode as _encode
from swarm.runtime.recording.outcome import Presence, outcome
from swarm.runtime.recording.recorder import NotWritten
from swarm.runtime.recording.recovery import replay, unsupervised
from swarm.runtime.recording.stream import StreamWriter, clear, last_run, next_segment
from swarm.runtime.supervisor.supervisor_bus import SupervisorBus

log = logging.getLogger("swarm.supervisor")


class SupervisorDisk(SupervisorBus):
    def _start_stream(self) -> None:
        directory = self.out_dir / "stream"
        own_events, self.recorder.events = self.recorder.events, []
        try:
            if self.adopted_at_t is None:
                clear(directory)
                number = 1
            else:
                earlier = [s for s in last_run(directory, self.keys.formation) if s.stopped is None]
                if earlier:
                    self.unsupervised = unsupervised(replay(earlier, self.recorder), self.adopted_at_t)
                else:  # the run's beginning is not on disk here: since when nobody recorded is unknown
                    self.unsupervised = [{"from_t": None, "to_t": self.adopted_at_t, "gap_s": None}]
                number = max(next_segment(directory), 2)
        except OSError as exc:
            log.warning("supervisor: cannot read or clear %s (%s)", directory, exc)
            number = 2 if self.adopted_at_t is not None else 1
            if self.adopted_at_t is not None:
                self.unsupervised = [{"from_t": None, "to_t": self.adopted_at_t, "gap_s": None}]
        self.recorder.events += own_events
        self.segments = number
        self.stream = StreamWriter(directory, number, on_fail=self._stream_failed)
        self.stream.start(self._header())
        for ev in own_events:
            self.stream.event(ev)

    def _header(self) -> dict[str, Any]:
        return {
            "formation": self.keys.formation,
            "scenario_json": self.scenario.model_dump_json(),
            "mode": self.mode,
            "period_s": self.period_s,
            "run": self.run_id,
            "segment": self.segments,
            "revision": self.revision,
            "adopted_at_t": self.adopted_at_t,
            "violations": [{"condition": v.condition, "message": v.message} for v in self.violations],
        }

    def _stream_failed(self, message: str, detail: dict[str, Any]) -> None:
        self._event("disk-error", [], what="stream", **detail)

    def _flush(self, force: bool = False) -> None:
        """Held refusals out as events, the counters and the buffer to disk (every flush_s)."""
        if self.states_in is not None and self.states_in.overflow:
            self.dropped["backlog"] = self.states_in.overflow  # states the supervisor could not keep up with
        for detail in self.refusals.due(self.mono(), force):
            self._event("refused", [], **detail)
        if self.stream is not None:
            counters = (dict(self.dropped), dict(self.refusals.counts))
            if counters != self._counters_written:
                self.stream.counters(*counters)
                self._counters_written = counters
            self.stream.flush()

    # ---- the end ----

    def _finish(self) -> dict[str, Any]:
        """Stop the agents, close the stream with the outcome, write the results (a full disk: one
        line and an event saying what was kept; never a traceback)."""
        self._flush(force=True)
        t = self.mission_time()
        lost = Presence.from_events(self.recorder.events).lost(t)
        stopped = outcome(self.requested, self.ran_to_end, lost)
        control = _encode(Control(command="stop", reason=stopped, run=self.run_id))
        self.own.sent(self.keys.control, control)
        self.bus.put(self.keys.control, control)
        stop_ev: dict[str, Any] = {"t": t, "kind": "stopped", "agents": [], "reason": stopped}
        if self.error:
            stop_ev["error"] = self.error
        self.recorder.events.append(stop_ev)
        if self.stream is not None:
            self.stream.event(stop_ev)
            self.stream.close()
        extra = self._runtime_extra(lost)
        try:
            summary = self.recorder.write(self.out_dir, self.mode, stopped, self.dropped, self.violations, extra)
        except NotWritten as exc:
            summary = exc.summary
            kept = f"the stream, {self.stream.kept()}" if self.stream is not None else "nothing"
            message = f"cannot write the results into {self.out_dir}: {exc.cause}; kept {kept}"
            log.error("supervisor: %s", message)
            summary["runtime"]["write_error"] = message
            self._event("disk-error", [], what="results", error=str(exc.cause), kept=kept)
        # Published once the results are on disk: whoever waits for "stopped" may read them.
        self._put(self.keys.events, Event(t=t, kind="stopped", detail={"reason": stopped, "run": self.run_id}))
        return summary

    def _runtime_extra(self, lost: list[dict[str, Any]]) -> dict[str, Any]:
        extra: dict[str, Any] = {"run": self.run_id, "lost": lost, "refused_by_supervisor": dict(self.refusals.counts)}
        extra["segments"] = self.segments
        if self.adopted_at_t is not None:
            extra["adopted_at_t"] = self.adopted_at_t
            extra["unsupervised"] = self.unsupervised
        if self.error:
            extra["error"] = self.error
        if self.stream is not None and self.stream.failed is not None:
            extra["stream_error"] = f"{self.stream.failed}; kept {self.stream.kept()}"
        return extra

    def write(self) -> dict[str, Any]:
        """Write the results as they stand (trajectory.csv, summary.json, events.jsonl, ...)."""
        lost = Presence.from_events(self.recorder.events).lost(self.mission_time())
        stopped = outcome(self.requested, self.ran_to_end, lost)
        extra = self._runtime_extra(lost)
        return self.recorder.write(self.out_dir, self.mode, stopped, self.dropped, self.violations, extra)
