"""The supervisor's layer of the admission path (swarm/runtime/protocol/admission.py): which agent
states it records, and which commands are its own.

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

import msgspec

from swarm.runtime.protocol.admission import (
    MAX_SEQ_STEP,
    SEQ_LIMIT,
    WINDOW_S,
    Inbound,
    RefusalReporter,
    Sequences,
    StateAdmission,
    window_problem,
)
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import AgentState, Clock, Control, Decoder, Dropped, Tick


class StateIntake(StateAdmission):
    """The supervisor's admission of states: the ranges at decoding, then the sequence, then the window."""

    def __init__(self, keys: Keys, size: int, *, max_seq_step: int = MAX_SEQ_STEP, window_s: float = WINDOW_S) -> None:
        super().__init__(keys, size, Inbound(by="supervisor"))
        self.window_s = window_s
        self.sequences = Sequences(max_seq_step)
        self.dropped: Counter[str] = self.inbound.dropped
        self.last_seq = self.sequences.last  # per agent, this epoch; absent: no baseline yet

    @property
    def max_seq_step(self) -> int:
        return self.sequences.max_step

    def epoch(self, agent: int) -> None:
        """The agent's liveliness token went or came back: its next state starts a new sequence."""
        self.sequences.epoch(agent)

    def admit(self, s: AgentState, now: float | None, last_tick: int | None = None) -> bool:
        """Whether to record s, at supervisor mission time `now` (None: not known yet, no time check)
        with ticks up to `last_tick` issued (lockstep; None: no tick check). True moves the sequence."""
        w = self.window_s
        reason = self.sequences.problem(s.agent, s.seq) or window_problem(s, now, w, last_tick, behind_s=w)
        if reason is not None:
            self.inbound.drop(reason)
            return False
        self.sequences.last[s.agent] = s.seq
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


class Refusals(RefusalReporter):
    """Refused commands by reason; an event's worth (by "supervisor") at most once per reason per every_s."""

    def __init__(self, every_s: float = 1.0) -> None:
        super().__init__("supervisor", every_s)


__all__ = ["MAX_SEQ_STEP", "SEQ_LIMIT", "WINDOW_S", "OwnMessages", "Refusals", "StateIntake"]
