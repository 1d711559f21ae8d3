"""The supervisor's trust boundary: which agent states it records, and which commands are its own.

StateIntake takes every state payload before the roster or the recorder sees it, and drops (counting
by reason, in `dropped`):
    malformed, version, non_finite   not a valid AgentState (swarm.runtime.protocol.messages.Decoder)
    unknown_sender                   not from the agent whose key it came on, or outside the formation
    seq_range, tick_range            a sequence number or tick no counter can reach (seq < 0 or >= 2^53,
                                     tick < -1)
    duplicate                        the agent's last accepted seq again (a partitioned agent puts a
                                     crossing tick on two cells)
    stale                            an older seq: a replay (never recorded: the recording cannot be
                                     falsified by replaying an agent's states)
    seq_jump                         a seq more than max_seq_step past the last one: a sender that
                                     restarted is recognised by its new liveliness epoch (`epoch`),
                                     not by trusting a huge seq
    future, past                     t more than window_s ahead of the supervisor's mission time, or
                                     before the mission (or, lockstep, a tick not issued yet)
Dropped states never move the sequence tracking. No value raises (Python ints, no numpy here).

OwnMessages and Refusals: a Tick, Clock or Control on the formation's keys that this supervisor did
not put (another run's id, or one it never issued) is refused: counted, and published as an Event
"refused" at most once per reason per `every_s`, with how many there were.
"""

from __future__ import annotations

from collections import Counter, deque
from typing import Any

import msgspec

from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import AgentState, Clock, Control, Decoder, Dropped, Tick

MAX_SEQ_STEP = 10**6
WINDOW_S = 2.0
SEQ_LIMIT = 2**53

_STATE = Decoder(AgentState)


class StateIntake:
    def __init__(self, keys: Keys, size: int, *, max_seq_step: int = MAX_SEQ_STEP, window_s: float = WINDOW_S) -> None:
        self.keys = keys
        self.size = size
        self.max_seq_step = max_seq_step
        self.window_s = window_s
        self.dropped: Counter[str] = Counter()
        self.last_seq: dict[int, int] = {}  # per agent, this epoch; absent: no baseline yet

    def epoch(self, agent: int) -> None:
        """The agent's liveliness token went or came back: its next state starts a new sequence."""
        self.last_seq.pop(agent, None)

    def decode(self, key: str, payload: bytes) -> AgentState | None:
        """The state in a payload from `key`, or None (counted) if unusable whatever the time."""
        return self.decode_from(self.keys.agent_of(key), payload)

    def decode_from(self, sender: int | None, payload: bytes) -> AgentState | None:
        """As decode, for a payload known to come from agent `sender` (a StateLog's states)."""
        try:
            s: AgentState = _STATE.decode(payload)
        except Dropped as exc:
            self.dropped[exc.reason] += 1
            return None
        if sender is None or s.agent != sender or not 1 <= s.agent <= self.size:
            reason = "unknown_sender"
        elif not 0 <= s.seq < SEQ_LIMIT:
            reason = "seq_range"
        elif s.tick < -1:
            reason = "tick_range"
        else:
            return s
        self.dropped[reason] += 1
        return None

    def admit(self, s: AgentState, now: float | None, last_tick: int | None = None) -> bool:
        """Whether to record s, at supervisor mission time `now` (None: not known yet, no time check)
        with ticks up to `last_tick` issued (lockstep; None: no tick check). True moves the sequence."""
        agent, seq = s.agent, s.seq
        last = self.last_seq.get(agent)
        reason = None  # this runs for every state: the common case in a lookup and a few comparisons
        if last is not None and (seq <= last or seq - last > self.max_seq_step):
            reason = "duplicate" if seq == last else "stale" if seq < last else "seq_jump"
        elif s.tick >= 0:
            if (last_tick is not None and s.tick > last_tick) or (now is not None and s.t > now + self.window_s):
                reason = "future"
            elif s.t < -self.window_s:
                reason = "past"
        if reason is not None:
            self.dropped[reason] += 1
            return False
        self.last_seq[agent] = seq
        return True

    def take(self, key: str, payload: bytes, now: float | None, last_tick: int | None = None) -> AgentState | None:
        s = self.decode(key, payload)
        return s if s is not None and self.admit(s, now, last_tick) else None


class OwnMessages:
    """The last `keep` payloads this supervisor put on each command key (tick, clock, control), to
    tell its own (which it hears too) from anyone else's."""

    def __init__(self, keys: Keys, run: str, keep: int = 256) -> None:
        self.run = run
        self.kinds = {keys.tick: ("tick", Decoder(Tick)), keys.clock: ("clock", Decoder(Clock))}
        self.kinds[keys.control] = ("control", Decoder(Control))
        self._recent: dict[str, deque[bytes]] = {k: deque(maxlen=keep) for k in self.kinds}
        self._seen: dict[str, Counter[bytes]] = {k: Counter() for k in self.kinds}

    def sent(self, key: str, payload: bytes) -> None:
        recent, seen = self._recent[key], self._seen[key]
        if len(recent) == recent.maxlen:
            old = recent[0]
            seen[old] -= 1
            if seen[old] <= 0:
                del seen[old]
        recent.append(payload)
        seen[payload] += 1

    def forged(self, key: str, payload: bytes) -> tuple[str, str] | None:
        """None if this supervisor put this payload lately; else (reason, why): reason is
        "forged-tick" | "forged-clock" | "forged-control", why "malformed" | "other run" | "not issued"."""
        if key not in self.kinds or payload in self._seen[key]:
            return None
        kind, dec = self.kinds[key]
        try:
            msg: msgspec.Struct = dec.decode(payload)
        except Dropped:
            return f"forged-{kind}", "malformed"
        return f"forged-{kind}", ("other run" if getattr(msg, "run", "") != self.run else "not issued")


class Refusals:
    """Refused commands by reason; an event's worth at most once per reason per every_s."""

    def __init__(self, every_s: float = 1.0) -> None:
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
        return {"by": "supervisor", "reason": reason, "count": n, **detail}


__all__ = ["MAX_SEQ_STEP", "SEQ_LIMIT", "WINDOW_S", "OwnMessages", "Refusals", "StateIntake"]
