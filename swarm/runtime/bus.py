"""The small bus every node talks through, and an in-memory implementation of it.

What swarm needs of Zenoh, and no more: put (through a declared publisher for hot keys),
subscribe with a callback or a drainable inbox, queryables and requests, liveliness tokens and
their subscribers. `ZenohBus` (swarm/runtime/zenoh_bus.py) is the real one; `MemoryBus` routes
by key expression inside one process, so nodes, drivers and whole formations run in unit tests
without a network (like httpx's MockTransport).

Callbacks may run on another thread (Zenoh's): they must only file data or hand it to an event
loop, never block or call the bus. Every handle is a context manager; the bus closes what is
still open when it closes.
"""

from __future__ import annotations

import asyncio
import functools
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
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


def _forget_on_close(h: Handle, owner: list[Handle]) -> None:
    """Keep h in its bus's list of open handles until it is closed (by anyone)."""
    close = h._on_close
    assert close is not None

    def on_close() -> None:
        close()
        if h in owner:
            owner.remove(h)

    h._on_close = on_close
    owner.append(h)


class _Ring:
    """A bounded FIFO filled from any thread."""

    def __init__(self, capacity: int) -> None:
        self.items: deque[Sample] = deque(maxlen=capacity)
        self.lock = threading.Lock()

    def push(self, s: Sample) -> None:
        with self.lock:
            self.items.append(s)

    def drain(self) -> list[Sample]:
        with self.lock:
            out = list(self.items)
            self.items.clear()
        return out


@dataclass
class _MemoryQuery:
    key: str
    payload: bytes
    replies: list[Reply] = field(default_factory=list)
    answered: asyncio.Event = field(default_factory=asyncio.Event)

    def reply(self, key: str, payload: bytes) -> None:
        self.replies.append(Reply(key, payload, True))
        self.answered.set()

    def reply_err(self, payload: bytes) -> None:
        self.replies.append(Reply(self.key, payload, False))
        self.answered.set()


class MemoryNetwork:
    """What several MemoryBus 'sessions' share: subscriptions, queryables, live tokens."""

    def __init__(self) -> None:
        self.subs: list[tuple[str, Callable[[Sample], None]]] = []
        self._routes: dict[str, list[Callable[[Sample], None]]] = {}  # key -> its subscribers' callbacks
        self.queryables: list[tuple[str, Callable[[Query], None]]] = []
        self.tokens: list[str] = []
        self.watchers: list[tuple[str, Callable[[Sample], None]]] = []
        self.puts = 0

    def session(self) -> MemoryBus:
        return MemoryBus(self)

    def add_sub(self, entry: tuple[str, Callable[[Sample], None]]) -> None:
        self.subs.append(entry)
        self._routes.clear()

    def remove_sub(self, entry: tuple[str, Callable[[Sample], None]]) -> None:
        if entry in self.subs:
            self.subs.remove(entry)
            self._routes.clear()

    def routes(self, key: str) -> list[Callable[[Sample], None]]:
        """The callbacks of the subscriptions matching a key, in subscription order (cached until
        the subscriptions change; a put delivers to the list it started with, as the old snapshot)."""
        cbs = self._routes.get(key)
        if cbs is None:
            cbs = self._routes[key] = [cb for expr, cb in self.subs if key_matches(expr, key)]
        return cbs


class MemoryBus:
    """One session on a MemoryNetwork. Callbacks run synchronously inside put (nodes hand them to
    their loop, as they do with Zenoh's threads)."""

    def __init__(self, network: MemoryNetwork | None = None) -> None:
        self.net = network or MemoryNetwork()
        self._handles: list[Handle] = []

    def _track(self, h: Handle) -> Handle:
        _forget_on_close(h, self._handles)
        return h

    def _remove(self, table: list[tuple[str, Callable[..., None]]], entry: tuple[str, Callable[..., None]]) -> None:
        if entry in table:
            table.remove(entry)

    def put(self, key: str, payload: bytes, block: bool = False) -> None:
        self.net.puts += 1
        sample = Sample(key, payload)
        for cb in self.net.routes(key):
            cb(sample)

    def publisher(self, key: str, block: bool = False) -> Publisher:
        p = Publisher(lambda payload: self.put(key, payload), lambda: None)
        self._track(p)
        return p

    def subscribe(self, key_expr: str, callback: Callable[[Sample], None]) -> Handle:
        entry = (key_expr, callback)
        self.net.add_sub(entry)
        return self._track(Handle(lambda: self.net.remove_sub(entry)))

    def inbox(self, key_expr: str, capacity: int = 4096) -> Inbox:
        ring = _Ring(capacity)
        entry = (key_expr, ring.push)
        self.net.add_sub(entry)
        box = Inbox(capacity, lambda: self.net.remove_sub(entry), ring.drain)
        self._track(box)
        return box

    def queryable(self, key: str, handler: Callable[[Query], None]) -> Handle:
        entry = (key, handler)
        self.net.queryables.append(entry)
        return self._track(Handle(lambda: self._remove(self.net.queryables, entry)))

    async def request(self, key_expr: str, payload: bytes = b"", timeout_s: float = 1.0) -> list[Reply]:
        queries = []
        for key, handler in list(self.net.queryables):
            if key_matches(key_expr, key) or key_matches(key, key_expr):
                q = _MemoryQuery(key_expr, payload)
                handler(q)
                queries.append(q)
        if queries:
            try:
                await asyncio.wait_for(asyncio.gather(*(q.answered.wait() for q in queries)), timeout_s)
            except TimeoutError:
                pass
        return [r for q in queries for r in q.replies]

    def token(self, key: str) -> Handle:
        self.net.tokens.append(key)
        self._notify(Sample(key, b"", "put"))

        def drop() -> None:
            if key in self.net.tokens:
                self.net.tokens.remove(key)
                self._notify(Sample(key, b"", "delete"))

        return self._track(Handle(drop))

    def _notify(self, s: Sample) -> None:
        for expr, cb in list(self.net.watchers):
            if key_matches(expr, s.key):
                cb(s)

    def watch_alive(self, key_expr: str, callback: Callable[[Sample], None]) -> Handle:
        entry = (key_expr, callback)
        self.net.watchers.append(entry)
        for key in list(self.net.tokens):
            if key_matches(key_expr, key):
                callback(Sample(key, b"", "put"))
        return self._track(Handle(lambda: self._remove(self.net.watchers, entry)))

    async def alive(self, key_expr: str, timeout_s: float = 1.0) -> list[str]:
        return [k for k in self.net.tokens if key_matches(key_expr, k)]

    def close(self) -> None:
        """Close what this session declared; its tokens go (watchers see DELETE), like a closed session."""
        while self._handles:
            self._handles.pop().close()

    def __enter__(self) -> MemoryBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = [
    "Bus",
    "Handle",
    "Inbox",
    "MemoryBus",
    "MemoryNetwork",
    "Publisher",
    "Query",
    "Reply",
    "Sample",
    "key_matches",
]
