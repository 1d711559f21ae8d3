"""The dashboard's loop: a bus source feeding the formation model, its batches into a sink.

Every poll_s the bus inboxes are drained into the model; every batch_s what the model produced
goes to the sink as one batch; every flush_s the sink is flushed. It runs until `stop` is set,
or until the supervisor has said stop (Control) and nothing came for quiet_s.
"""

from __future__ import annotations

import asyncio
import time
from typing import Protocol

from swarm.io.dashboard.batch import Batch
from swarm.io.dashboard.model import FormationModel
from swarm.io.dashboard.source import BusSource
from swarm.runtime.bus import Bus
from swarm.runtime.clock import MissionClock


class Sink(Protocol):
    def write(self, batch: Batch) -> None: ...

    def flush(self) -> None: ...


class Dashboard:
    def __init__(
        self,
        bus: Bus,
        formation: str,
        sink: Sink,
        *,
        poll_s: float = 0.05,
        batch_s: float = 0.25,
        flush_s: float = 1.0,
        quiet_s: float = 0.5,
        announce_s: float = 1.0,
    ) -> None:
        self.model = FormationModel()
        self.clock = MissionClock()
        self.source = BusSource(bus, formation, self.model, self.clock)
        self.sink = sink
        self.poll_s, self.batch_s, self.flush_s = poll_s, batch_s, flush_s
        self.quiet_s, self.announce_s = quiet_s, announce_s
        self.lag_s: list[float] = []  # realtime: how far the logged data trailed mission time, per batch

    @property
    def states(self) -> int:
        return self.model.states

    def write(self) -> None:
        """Hand what the model produced since the last batch to the sink."""
        batch = self.model.take()
        if batch.empty:
            return
        self.sink.write(batch)
        c = batch.coordination
        if c is not None and self.clock.ready:
            self.lag_s.append(max(0.0, self.clock.now() - float(c.t[-1])))

    async def run(self, stop: asyncio.Event | None = None) -> None:
        """Record until `stop` is set or the run has ended; the sink is left open (its owner closes it)."""
        stop = stop or asyncio.Event()
        self.source.open()
        fetch = asyncio.create_task(self.source.fetch_reference())
        now = time.monotonic()
        last_batch = last_flush = last_item = last_announce = now
        try:
            while not stop.is_set():
                if self.source.poll():
                    last_item = time.monotonic()
                now = time.monotonic()
                if self.source.finished and now - last_item > self.quiet_s:
                    break
                if self.source.waiting and now - last_announce >= self.announce_s:
                    self.source.announce()
                    last_announce = now
                if now - last_batch >= self.batch_s:
                    self.write()
                    last_batch = now
                if now - last_flush >= self.flush_s:
                    self.sink.flush()
                    last_flush = now
                try:
                    await asyncio.wait_for(stop.wait(), self.poll_s)
                except TimeoutError:
                    pass
            self.source.poll()  # what arrived last
        finally:
            fetch.cancel()
            self.source.close()
            self.write()
            self.sink.flush()
