"""The recording on disk as the run goes: append-only segments of length-prefixed frames.

OUT/stream/segment-<n>.msgpack, one per supervisor of a run (one that adopts a running formation
writes the next number). A frame is 1 byte of kind, 4 bytes of big-endian length, the payload:
    H  header, JSON: formation, scenario_json, mode, period_s, run, segment, revision,
       adopted_at_t (None for a fresh run), violations [{condition, message}]
    S  an AgentState the supervisor accepted, msgpack as it arrived
    E  an event, JSON as in events.jsonl (not the edge events: they follow from the states)
    R  a new reference in force, JSON: revision, scenario_json, t
    C  the supervisor's counters so far, JSON: dropped (states), refused (commands)
Frames go through a buffer written out by flush() (the supervisor calls it every flush_s, and it
runs by itself past max_buffer bytes), so a supervisor killed with -9 loses at most the last
flush interval; a frame cut by the kill is ignored when reading. A write that fails (ENOSPC, a
read-only disk) stops the stream once, through on_fail, with what was kept; the run goes on.
"""

from __future__ import annotations

import errno
import json
import logging
import re
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

log = logging.getLogger("swarm.supervisor")

_FRAME = struct.Struct(">cI")
_SEGMENT = re.compile(r"^segment-(\d+)\.msgpack$")
FLUSH_S = 0.5
MAX_BUFFER = 1 << 20


def frame(kind: bytes, payload: bytes) -> bytes:
    return _FRAME.pack(kind, len(payload)) + payload


class StreamWriter:
    def __init__(
        self,
        directory: Path,
        segment: int,
        on_fail: Callable[[str, dict[str, Any]], None] | None = None,
        max_buffer: int = MAX_BUFFER,
    ) -> None:
        self.path = directory / f"segment-{segment}.msgpack"
        self.segment = segment
        self.on_fail = on_fail
        self.max_buffer = max_buffer
        self.failed: str | None = None
        self.frames_written = 0
        self.bytes_written = 0
        self.t_written: float | None = None  # mission time of the last state on disk
        self._buf = bytearray()
        self._buffered = 0
        self._t_buffered: float | None = None
        self._fh: IO[bytes] | None = None

    def start(self, header: dict[str, Any]) -> None:
        """Create the segment and write the header, then what was appended before."""
        self._buf[:0] = frame(b"H", json.dumps(header).encode())
        self._buffered += 1
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = self.path.open("wb")
        except OSError as exc:
            self._fail(exc)
            return
        self.flush()

    def state(self, payload: bytes, t: float) -> None:
        self._append(b"S", payload)
        self._t_buffered = t if self._t_buffered is None else max(self._t_buffered, t)

    def event(self, ev: dict[str, Any]) -> None:
        self._append(b"E", json.dumps(ev).encode())

    def reference(self, revision: int, scenario_json: str, t: float) -> None:
        self._append(b"R", json.dumps({"revision": revision, "scenario_json": scenario_json, "t": t}).encode())

    def counters(self, dropped: dict[str, int], refused: dict[str, int]) -> None:
        self._append(b"C", json.dumps({"dropped": dropped, "refused": refused}).encode())

    def _append(self, kind: bytes, payload: bytes) -> None:
        if self.failed is not None:
            return
        self._buf += frame(kind, payload)
        self._buffered += 1
        if len(self._buf) >= self.max_buffer and self._fh is not None:
            self.flush()

    def flush(self) -> None:
        """Write out the buffer (a no-op before start, after close or once failed)."""
        if self._fh is None or self.failed is not None or not self._buf:
            return
        data, n, t = bytes(self._buf), self._buffered, self._t_buffered
        self._buf.clear()
        self._buffered = 0
        try:
            self._write(data)
        except OSError as exc:
            self._fail(exc)
            return
        self.frames_written += n
        self.bytes_written += len(data)
        if t is not None:
            self.t_written = t

    def _write(self, data: bytes) -> None:
        assert self._fh is not None
        self._fh.write(data)
        self._fh.flush()

    def close(self) -> None:
        self.flush()
        fh, self._fh = self._fh, None
        if fh is not None:
            try:
                fh.close()
            except OSError as exc:
                self._fail(exc)

    def kept(self) -> str:
        upto = "" if self.t_written is None else f", states up to t = {self.t_written:.3f} s"
        return f"{self.frames_written} frames ({self.bytes_written} bytes{upto}) in {self.path}"

    def _fail(self, exc: OSError) -> None:
        self._buf.clear()
        fh, self._fh = self._fh, None
        if fh is not None:
            try:
                fh.close()
            except OSError:
                pass
        name = errno.errorcode.get(exc.errno or 0, "OSError")
        self.failed = f"{exc.strerror or exc} ({name})"
        kept = self.kept()
        msg = f"cannot write the recording's stream {self.path}: {self.failed}; kept {kept}; the run goes on"
        log.error("supervisor: %s, recorded in memory only", msg)
        if self.on_fail is not None:
            self.on_fail(msg, {"path": str(self.path), "error": self.failed, "errno": name, "kept": kept})


# ---- reading ----


def read_frames(path: Path) -> Iterator[tuple[str, bytes]]:
    """The frames of a segment, in order; a truncated last frame is left out."""
    data = path.read_bytes()
    pos = 0
    while pos + _FRAME.size <= len(data):
        kind, n = _FRAME.unpack_from(data, pos)
        start = pos + _FRAME.size
        if start + n > len(data):
            return
        yield kind.decode("latin-1"), data[start : start + n]
        pos = start + n


@dataclass
class Segment:
    path: Path
    number: int
    header: dict[str, Any]
    frames: list[tuple[str, bytes]] = field(default_factory=list)

    @property
    def stopped(self) -> str | None:
        """The outcome of its "stopped" event, if its supervisor got to write one (a clean end)."""
        last = next((payload for kind, payload in reversed(self.frames) if kind == "E"), b"{}")
        try:
            ev = json.loads(last)
        except ValueError:
            return None
        return str(ev.get("reason", "")) if isinstance(ev, dict) and ev.get("kind") == "stopped" else None


def segment_paths(directory: Path) -> list[tuple[int, Path]]:
    found = [(int(m.group(1)), p) for p in directory.glob("segment-*.msgpack") if (m := _SEGMENT.match(p.name))]
    return sorted(found)


def read_segment(number: int, path: Path) -> Segment | None:
    """A segment, or None if it has no readable header."""
    frames = list(read_frames(path))
    if not frames or frames[0][0] != "H":
        return None
    try:
        header = json.loads(frames[0][1])
    except ValueError:
        return None
    return Segment(path, number, header, frames[1:]) if isinstance(header, dict) else None


def last_run(directory: Path, formation: str | None = None) -> list[Segment]:
    """The segments of the latest run in a stream directory: from its last fresh segment (no
    adopted_at_t), through those of supervisors that adopted it; a segment after one that ended
    cleanly, or of another formation, starts a run of its own."""
    chain: list[Segment] = []
    for number, path in segment_paths(directory):
        seg = read_segment(number, path)
        if seg is None or (formation is not None and seg.header.get("formation") != formation):
            continue
        fresh = seg.header.get("adopted_at_t") is None
        other = bool(chain) and chain[-1].header.get("formation") != seg.header.get("formation")
        if fresh or other or not chain or chain[-1].stopped is not None:
            chain = [seg]
        else:
            chain.append(seg)
    return chain


def next_segment(directory: Path) -> int:
    paths = segment_paths(directory)
    return paths[-1][0] + 1 if paths else 1


def clear(directory: Path) -> None:
    """A fresh run: the segments of an earlier run in this directory go."""
    for _, path in segment_paths(directory):
        path.unlink(missing_ok=True)


__all__ = [
    "FLUSH_S",
    "MAX_BUFFER",
    "Segment",
    "StreamWriter",
    "clear",
    "last_run",
    "next_segment",
    "read_frames",
    "read_segment",
    "segment_paths",
]
