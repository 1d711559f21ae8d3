"""The inbound boundary of a node: every payload is decoded here, and every drop counted by reason.

Drops that look like an attack or a fault (not plain garbage) are also reported, at most once a
second per reason, through `on_refused` (the node publishes them as "refused" events).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import msgspec

from swarm.runtime.protocol.messages import Decoder, Dropped

M = TypeVar("M", bound=msgspec.Struct)
REPORTED = (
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


class Inbound:
    def __init__(self, now: Callable[[], float] | None = None) -> None:
        self.dropped: dict[str, int] = {}
        self._decoders: dict[type[Any], Decoder] = {}
        self._now = now
        self._reported_at: dict[str, float] = {}
        self.on_refused: Callable[[str, int], None] | None = None

    def drop(self, reason: str) -> None:
        n = self.dropped[reason] = self.dropped.get(reason, 0) + 1
        if self.on_refused is None or self._now is None or reason not in REPORTED:
            return
        now = self._now()
        if now - self._reported_at.get(reason, -1e18) >= 1.0:
            self._reported_at[reason] = now
            self.on_refused(reason, n)

    def decoder(self, kind: type[Any]) -> Decoder:
        """The strict decoder of one message type (its decode raises Dropped: count it with drop)."""
        dec = self._decoders.get(kind)
        if dec is None:
            dec = self._decoders[kind] = Decoder(kind)
        return dec

    def decode(self, kind: type[M], payload: bytes) -> M | None:
        dec = self.decoder(kind)
        try:
            msg: M = dec.decode(payload)
        except Dropped as exc:
            self.drop(exc.reason)
            return None
        return msg
