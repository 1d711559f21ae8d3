"""The small bus every node talks through: what swarm needs of Zenoh, and no more.

put (through a declared publisher for hot keys), subscribe with a callback or a drainable inbox,
queryables and requests, liveliness tokens and their subscribers. `ZenohBus`
(swarm/runtime/bus/zenoh_bus.py) is the real one; `MemoryBus` (swarm/runtime/bus/memory.py)
routes by key expression inside one process, so nodes, drivers and whole formations run in unit
tests without a network (like httpx's MockTransport).

Callbacks may run on another thread (Zenoh's): they must only file data or hand it to an event
loop, never block or call the bus. Every handle is a context manager; the bus closes what is
still open when it closes.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import Literal, NamedTuple, Protocol

Kind = Literal["put", "delete"]


class Sample(NamedTuple):
    """A received sample. A named tuple: one is made per sample drained (a host of 125 robots
    drains thousands a second), and a frozen dataclass costs about twice as much to make."""

    key: str
    payload: bytes
    kind: Kind = "put"


@dataclass(frozen=True)
class Reply:
    key: str
    payload: bytes
    ok: bool = True


class Query(Protocol):
    """A request reaching a queryable: answer it once with reply or reply_err."""

    @property
    def key(self) -> str: ...

    @property
    def payload(self) -> bytes: ...

    def reply(self, key: str, payload: bytes) -> None: ...

    def reply_err(self, payload: bytes) -> None: ...


class Handle:
    """Something declared on the bus; closed once (by `with`, close(), or the bus closing)."""

    def __init__(self, on_close: Callable[[], None]) -> None:
        self._on_close: Callable[[], None] | None = on_close

    def close(self) -> None:
        fn, self._on_close = self._on_close, None
        if fn is not None:
            fn()

    @property
    def closed(self) -> bool:
        return self._on_close is None

    def __enter__(self) -> Handle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Publisher(Handle):
    def __init__(self, put: Callable[[bytes], None], on_close: Callable[[], None]) -> None:
        super().__init__(on_close)
        self.put = put


class Inbox(Handle):
    """Samples waiting to be taken at the consumer's pace; the oldest go first when full."""

    def __init__(self, capacity: int, on_close: Callable[[], None], drain: Callable[[], list[Sample]]) -> None:
        super().__init__(on_close)
        self.capacity = capacity
        self._drain = drain

    def drain(self) -> list[Sample]:
        """Everything that arrived since the last drain, oldest first."""
        return self._drain()


class Bus(Protocol):
    def publisher(self, key: str, block: bool = False) -> Publisher:
        """block: when the send queue is full, wait for room instead of dropping the message
        (lockstep, where every state and log is waited for); the default drops (realtime: the
        next state supersedes it)."""
        ...

    def put(self, key: str, payload: bytes, block: bool = False) -> None:
        """block: as for publisher (wait for room in the send queue rather than drop)."""
        ...

    def subscribe(self, key_expr: str, callback: Callable[[Sample], None]) -> Handle: ...

    def inbox(self, key_expr: str, capacity: int = 4096) -> Inbox: ...

    def queryable(self, key: str, handler: Callable[[Query], None]) -> Handle: ...

    async def request(self, key_expr: str, payload: bytes = b"", timeout_s: float = 1.0) -> list[Reply]: ...

    def token(self, key: str) -> Handle: ...

    def watch_alive(self, key_expr: str, callback: Callable[[Sample], None]) -> Handle:
        """PUT for every live token (those already there first), DELETE when one goes."""
        ...

    async def alive(self, key_expr: str, timeout_s: float = 1.0) -> list[str]: ...

    def close(self) -> None: ...

    def __enter__(self) -> Bus: ...

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None: ...


@functools.lru_cache(maxsize=1 << 16)
def key_matches(expr: str, key: str) -> bool:
    """Whether a key expression (chunks, '*' one chunk, '**' any number) matches a concrete key."""
    return _match(expr.split("/"), key.split("/"))


def _match(e: list[str], k: list[str]) -> bool:
    if not e:
        return not k
    if e[0] == "**":
        return any(_match(e[1:], k[i:]) for i in range(len(k) + 1))
    if not k:
        return False
    return (e[0] == "*" or e[0] == k[0]) and _match(e[1:], k[1:])


def forget_on_close(h: Handle, owner: list[Handle]) -> None:
    """Keep h in its bus's list of open handles until it is closed (by anyone)."""
    close = h._on_close
    assert close is not None

    def on_close() -> None:
        close()
        if h in owner:
            owner.remove(h)

    h._on_close = on_close
    owner.append(h)
