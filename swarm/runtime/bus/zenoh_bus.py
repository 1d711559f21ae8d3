"""The bus over a real Zenoh session (the one every swarm process uses).

Subscriber callbacks run on Zenoh's threads (directly, not in a Python thread per subscription:
see subscribe); an inbox is a Zenoh RingChannel, so states wait inside Zenoh and cost no Python
until they are drained. Requests run Zenoh's blocking get in a
worker thread. Closing the bus undeclares what is still open, then closes the session.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import zenoh

from swarm.runtime.bus.api import Handle, Inbox, Publisher, Reply, Sample, forget_on_close
from swarm.runtime.bus.routes import Heard, RouteKeys, Settler

DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "zenoh" / "peer.json5"
DEFAULT_SUPERVISOR_ENDPOINT = "tcp/127.0.0.1:7447"


def zenoh_config(
    config_file: str | Path | None = None,
    connect: Sequence[str] = (),
    listen: Sequence[str] | None = None,
    mode: str | None = None,
) -> zenoh.Config:
    """A Zenoh config: the file (default: swarm's embedded peer config), then the overrides."""
    path = Path(config_file) if config_file else DEFAULT_CONFIG
    if not path.exists():
        raise FileNotFoundError(f"Zenoh config {str(path)!r} does not exist")
    try:
        conf = zenoh.Config.from_file(str(path))
    except Exception as exc:  # zenoh raises its own ZError with the parser's message
        raise ValueError(f"Zenoh config {str(path)!r} is not valid: {exc}") from exc
    if mode:
        conf.insert_json5("mode", json.dumps(mode))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    if listen is not None:
        conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    return conf


def _wild(key_expr: str) -> bool:
    """A key expression with wildcards: its samples' keys are declared (swarm/runtime/bus/routes.py)."""
    return "*" in key_expr


def _kind(sample: Any) -> str:
    return "put" if sample.kind == zenoh.SampleKind.PUT else "delete"


class _ZenohQuery:
    """A Zenoh query answered once (then dropped, which finalises it for the asker)."""

    def __init__(self, query: Any) -> None:
        self._q = query
        self.key = str(query.key_expr)
        self.payload = bytes(query.payload.to_bytes()) if query.payload is not None else b""

    def reply(self, key: str, payload: bytes) -> None:
        self._q.reply(key, payload)
        self._q.drop()

    def reply_err(self, payload: bytes) -> None:
        self._q.reply_err(payload)
        self._q.drop()


class ZenohBus:
    def __init__(self, config: zenoh.Config) -> None:
        self.session = zenoh.open(config)
        self._handles: list[Handle] = []
        self._routes = RouteKeys(self.session.declare_keyexpr, self.session.undeclare)
        self._settler = Settler(self._routes)

    def _closing(self, undeclare: Callable[[], None], heard: Heard | None) -> Callable[[], None]:
        """Undeclare a subscription, then let the keys it heard go (no sample on them is on its way)."""
        if heard is None:
            return undeclare

        def close() -> None:
            undeclare()
            self._routes.release(heard)

        return close

    def _track(self, entity: Any, heard: Heard | None = None) -> Handle:
        h = Handle(self._closing(entity.undeclare, heard))
        forget_on_close(h, self._handles)
        return h

    def publisher(self, key: str, block: bool = False) -> Publisher:
        congestion = zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
        pub = self.session.declare_publisher(key, congestion_control=congestion)
        h = Publisher(pub.put, pub.undeclare)
        forget_on_close(h, self._handles)
        return h

    def put(self, key: str, payload: bytes, block: bool = False) -> None:
        congestion = zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
        self.session.put(key, payload, congestion_control=congestion)

    def subscribe(self, key_expr: str, callback: Callable[[Sample], None]) -> Handle:
        hear = self._routes.watch() if _wild(key_expr) else None

        def on_sample(s: Any) -> None:
            key = str(s.key_expr)
            if hear is not None:
                hear(key)
            callback(Sample(key, s.payload.to_bytes(), _kind(s)))  # type: ignore[arg-type]

        # indirect=False: the callback runs on the Zenoh thread that routes the sample (for this
        # session's own puts, the putting thread), not in a Python thread of its own per subscription
        # fed by a channel. swarm's callbacks are short (no waiting but a brief lock, no Zenoh call)
        # and every zenoh-python call releases the GIL, so a Zenoh thread waiting for the GIL cannot
        # deadlock on us. Measured (swarm bench lockstep, one host of 12): 1.1-1.2 -> 0.51-0.61 ms per
        # tick, as each put no longer hands the GIL to a woken subscriber thread and waits for it back.
        handler = zenoh.handlers.Callback(on_sample, indirect=False)
        return self._track(self.session.declare_subscriber(key_expr, handler), hear)

    def inbox(self, key_expr: str, capacity: int = 4096) -> Inbox:
        sub = self.session.declare_subscriber(key_expr, zenoh.handlers.RingChannel(capacity))
        hear = self._routes.watch() if _wild(key_expr) else None

        def drain() -> list[Sample]:
            out = []
            while (s := sub.try_recv()) is not None:
                out.append(Sample(str(s.key_expr), s.payload.to_bytes()))
            if hear is not None:
                for sample in out:
                    hear(sample.key)
            return out

        box = Inbox(capacity, self._closing(sub.undeclare, hear), drain)
        forget_on_close(box, self._handles)
        return box

    def queryable(self, key: str, handler: Callable[[Any], None]) -> Handle:
        callback: Any = zenoh.handlers.Callback(lambda q: handler(_ZenohQuery(q)), indirect=False)  # as in subscribe
        return self._track(self.session.declare_queryable(key, callback))

    async def request(self, key_expr: str, payload: bytes = b"", timeout_s: float = 1.0) -> list[Reply]:
        def ask() -> list[Reply]:
            out = []
            for r in self.session.get(key_expr, payload=payload or None, timeout=timeout_s):
                if r.ok is not None:
                    out.append(Reply(str(r.ok.key_expr), r.ok.payload.to_bytes(), True))
                elif r.err is not None:
                    out.append(Reply(key_expr, r.err.payload.to_bytes(), False))
            return out

        return await asyncio.to_thread(ask)

    def token(self, key: str) -> Handle:
        return self._track(self.session.liveliness().declare_token(key))

    def watch_alive(self, key_expr: str, callback: Callable[[Sample], None]) -> Handle:
        def on_sample(s: Any) -> None:
            callback(Sample(str(s.key_expr), b"", _kind(s)))  # type: ignore[arg-type]

        sub = self.session.liveliness().declare_subscriber(key_expr, on_sample, history=True)
        return self._track(sub)

    async def alive(self, key_expr: str, timeout_s: float = 1.0) -> list[str]:
        def ask() -> list[str]:
            replies = self.session.liveliness().get(key_expr, timeout=timeout_s)
            return [str(r.ok.key_expr) for r in replies if r.ok is not None]

        return await asyncio.to_thread(ask)

    def close(self) -> None:
        self._settler.stop()
        while self._handles:
            self._handles.pop().close()
        self._routes.close()
        self.session.close()

    def __enter__(self) -> ZenohBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["DEFAULT_CONFIG", "DEFAULT_SUPERVISOR_ENDPOINT", "ZenohBus", "zenoh_config"]
