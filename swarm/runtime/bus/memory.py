"""The in-memory bus: several MemoryBus 'sessions' of one MemoryNetwork route by key expression
inside one process (the unit tests' network, swarm/runtime/bus/api.py for the interface)."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass, field

from swarm.runtime.bus.api import Handle, Inbox, Publisher, Query, Reply, Sample, forget_on_close, key_matches
from swarm.runtime.bus.handoff import Bounded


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
        forget_on_close(h, self._handles)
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
        ring: Bounded[Sample] = Bounded(capacity)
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


__all__ = ["MemoryBus", "MemoryNetwork"]
