"""The one admission path: every message an agent node or a supervisor takes off the bus passes
here before anything uses it (message authentication goes here next).

A state, at either end:
    payload -> decode (messages.Decoder: well-formed, this schema, finite numbers)
            -> sender (the agent whose key it came on, within the formation)
            -> window (not from the future nor from before the mission; lockstep: on the grid)
            -> sequence (not a replay, not a jump: Sequences)
            -> ranges (a seq and a tick a counter can reach)
Each check exists once, here, and returns None (admit) or the reason it is dropped under; the two
ends use them with their own limits and in their own order: the supervisor checks the ranges at
decoding and the sequence before the window (protocol/intake.py: StateIntake, it records what
it admits); an agent checks the window first, so a state from the future is "future" whatever
its seq, and the ranges last, so a known sender's absurd seq is a "seq_jump" (node/inlet.py and
node/peers.py: it keeps a few states per peer, and a cell crossing's repeat is harmless).
Commands (tick, control, reference, perturbation) are decoded by Inbound.decode and checked in
trust.py.

Inbound is one end's tally: every drop by reason in one Counter (`dropped`), and those that look
like an attack or a fault reported as "refused" events at most once per reason per second
(RefusalReporter, the supervisor's Refusals too).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from typing import Any, TypeVar

import msgspec

from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import AgentState, Decoder, Dropped

M = TypeVar("M", bound=msgspec.Struct)

#: Largest sequence step accepted from a known sender (a node's seq grows by B robots per tick): a
#: restarted sender is recognised by its new liveliness epoch, not by trusting a huge seq.
MAX_SEQ_STEP = 10**6
#: Sequence numbers at or past this no counter reaches (and a float still holds exactly).
SEQ_LIMIT = 2**53
#: The supervisor: a state timed more than this ahead of its mission time (or before the mission).
WINDOW_S = 2.0
#: An agent in realtime: a state stamped further ahead of its mission time than this is from a
#: forger or a broken clock (latency only ever makes states late).
FUTURE_S = 0.5
#: An agent in lockstep: states of ticks further ahead than this are not from a peer in step with it.
AHEAD_TICKS = 2
#: Drops an agent reports as "refused" events (the others are plain garbage or ordinary losses).
REPORTED = frozenset(
    (
        "foreign_run",
        "unexpected_tick",
        "off_grid",
        "future",
        "seq_jump",
        "bad_reference",
        "bad_perturbation",
        "clock_jump",
        "queue_full",
        "unknown_sender",
    )
)


class RefusalReporter:
    """Refusals by reason (`counts`); an event's worth at most once per reason per every_s, with
    how many there were since the last one (held ones come out with `due`)."""

    def __init__(self, by: str, every_s: float = 1.0) -> None:
        self.by = by
        self.every_s = every_s
        self.counts: Counter[str] = Counter()
        self._pending: dict[str, tuple[int, dict[str, Any]]] = {}
        self._last: dict[str, float] = {}

    def note(self, reason: str, now: float, **detail: Any) -> dict[str, Any] | None:
        """Count one refusal; the event detail to publish now, or None (held for `due`)."""
        self.counts[reason] += 1
        n, _ = self._pending.get(reason, (0, {}))
        self._pending[reason] = (n + 1, detail)
        return self._emit(reason, now) if now - self._last.get(reason, -1e300) >= self.every_s else None

    def due(self, now: float, force: bool = False) -> list[dict[str, Any]]:
        """Details of the held refusals whose interval has passed (all of them with force)."""
        ready = [r for r in self._pending if force or now - self._last.get(r, -1e300) >= self.every_s]
        return [self._emit(r, now) for r in ready]

    def _emit(self, reason: str, now: float) -> dict[str, Any]:
        n, detail = self._pending.pop(reason)
        self._last[reason] = now
        return {"by": self.by, "reason": reason, "count": n, **detail}


class Inbound:
    """One end's admission tally: decoders by message type, every drop counted by reason, and the
    REPORTED ones passed to `on_refused(reason, total so far)` at most once a second per reason."""

    def __init__(self, now: Callable[[], float] | None = None, by: str = "agent") -> None:
        self.dropped: Counter[str] = Counter()
        self.refusals = RefusalReporter(by)
        self.on_refused: Callable[[str, int], None] | None = None
        self._now = now
        self._decoders: dict[type[Any], Decoder] = {}

    def drop(self, reason: str) -> None:
        self.dropped[reason] += 1
        if self.on_refused is None or self._now is None or reason not in REPORTED:
            return
        if self.refusals.note(reason, self._now()) is not None:
            self.on_refused(reason, self.dropped[reason])

    def decoder(self, kind: type[Any]) -> Decoder:
        """The strict decoder of one message type (its decode raises Dropped: count it with drop)."""
        dec = self._decoders.get(kind)
        if dec is None:
            dec = self._decoders[kind] = Decoder(kind)
        return dec

    def decode(self, kind: type[M], payload: bytes) -> M | None:
        try:
            msg: M = self.decoder(kind).decode(payload)
        except Dropped as exc:
            self.drop(exc.reason)
            return None
        return msg


class StateAdmission:
    """The first checks of every AgentState payload: decoded, from the agent whose key it came on,
    within the formation of `size` robots, and (ranges=True) with a seq and tick in range."""

    def __init__(self, keys: Keys, size: int, inbound: Inbound, ranges: bool = True) -> None:
        self.keys = keys
        self.size = size
        self.inbound = inbound
        self.ranges = ranges
        self._decode = inbound.decoder(AgentState).decode

    def decode(self, key: str, payload: bytes) -> AgentState | None:
        """The state in a payload from `key`, or None (counted) if unusable whatever the time."""
        return self.decode_from(self.keys.agent_of(key), payload)

    def decode_from(self, sender: int | None, payload: bytes) -> AgentState | None:
        """As decode, for a payload known to come from agent `sender` (a StateLog's states)."""
        try:
            s: AgentState = self._decode(payload)
        except Dropped as exc:
            self.inbound.drop(exc.reason)
            return None
        if sender is None or s.agent != sender or not 1 <= sender <= self.size:
            reason: str | None = "unknown_sender"
        elif self.ranges:
            reason = range_problem(s)
        else:
            return s
        if reason is None:
            return s
        self.inbound.drop(reason)
        return None


def range_problem(s: AgentState) -> str | None:
    """A sequence number or tick no counter reaches (seq < 0 or >= 2^53, tick < -1). Python ints:
    no value raises."""
    if not 0 <= s.seq < SEQ_LIMIT:
        return "seq_range"
    if s.tick < -1:
        return "tick_range"
    return None


def window_problem(
    s: AgentState,
    now: float | None,
    ahead_s: float,
    last_tick: int | None = None,
    behind_s: float | None = None,
    grid_s: float | None = None,
) -> str | None:
    """When a state may be from: "future" past tick `last_tick` or stamped more than ahead_s past
    mission time `now` (None: no such check); then, of a tick >= 0, "off_grid" unless t = tick *
    grid_s (lockstep) and "past" if stamped before -behind_s."""
    if last_tick is not None and s.tick > last_tick:
        return "future"
    if now is not None and s.t > now + ahead_s:
        return "future"
    if s.tick >= 0:
        if grid_s is not None and abs(s.t - s.tick * grid_s) > 1e-6 + 1e-9 * abs(s.t):
            return "off_grid"
        if behind_s is not None and s.t < -behind_s:
            return "past"
    return None


class Sequences:
    """The last admitted seq of every sender in its current liveliness epoch (absent: no baseline)."""

    def __init__(self, max_step: int = MAX_SEQ_STEP) -> None:
        self.max_step = max_step
        self.last: dict[int, int] = {}

    def problem(self, agent: int, seq: int) -> str | None:
        """None, or "duplicate" (the last seq again), "stale" (an older one: a replay) or
        "seq_jump" (more than max_step past the last)."""
        last = self.last.get(agent)
        if last is None or last < seq <= last + self.max_step:
            return None
        return "duplicate" if seq == last else "stale" if seq < last else "seq_jump"

    def advance(self, agent: int, seq: int) -> None:
        self.last[agent] = seq

    def epoch(self, agent: int) -> None:
        """The sender's token went or came back (or it was forgotten): its next seq is a new baseline."""
        self.last.pop(agent, None)


__all__ = [
    "AHEAD_TICKS",
    "FUTURE_S",
    "MAX_SEQ_STEP",
    "REPORTED",
    "SEQ_LIMIT",
    "WINDOW_S",
    "Inbound",
    "RefusalReporter",
    "Sequences",
    "StateAdmission",
    "range_problem",
    "window_problem",
]
