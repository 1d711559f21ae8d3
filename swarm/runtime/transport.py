"""Zenoh sessions and the bridge from Zenoh's callback threads into asyncio.

Zenoh calls subscribers on its own threads; nothing here blocks or calls Zenoh inside a
callback: callbacks decode into caches or hand items to the event loop with call_soon_threadsafe.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import zenoh

DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "zenoh" / "peer.json5"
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


def open_session(conf: zenoh.Config) -> zenoh.Session:
    return zenoh.open(conf)


class LoopBridge:
    """Hands values from Zenoh threads to a coroutine-side callback on the event loop."""

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self.loop = loop

    def wrap(self, fn: Callable[..., Any]) -> Callable[..., None]:
        def callback(*args: Any) -> None:
            try:
                self.loop.call_soon_threadsafe(fn, *args)
            except RuntimeError:
                pass  # the loop has closed: the process is shutting down

        return callback


def payload_bytes(sample: Any) -> bytes:
    payload: bytes = sample.payload.to_bytes()  # already a bytes copy: no second copy
    return payload
