"""A node's robots on the bus: every handle they declare, held in one ExitStack and closed in one place.

subscriptions  the state keys its robots may hear: a fixed graph's neighbours, every state (range
               graph, safety filter), or the cells around its robots (partitioned keys, cells.py);
               in lockstep each burst goes to the loop at once (it may complete the barrier), in
               realtime states wait (stamped with their arrival, or in the bus's inboxes) for the tick
publishers     each robot's state key (or its cell's), log key, and past the observers' budget its
               view key (every n-th state: view_stride)
queryables     each robot's perturbation key
tokens         each robot's liveliness token
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

import numpy as np

from swarm.runtime.bus import Bus, Handle, Inbox, Publisher, Sample
from swarm.runtime.bus.handoff import Handoff, Stamped
from swarm.runtime.node.cells import Cell, CellListener, CellPublisher
from swarm.runtime.protocol.cadence import view_stride
from swarm.runtime.protocol.formation import FormationView
from swarm.runtime.protocol.keys import Keys

H = TypeVar("H", bound=Handle)
#: What the inlet takes: (key, payload, arrival time or None).
Received = Iterable[tuple[str, bytes, float | None]]


class Wiring:
    def __init__(self, bus: Bus, keys: Keys, ids: list[int], view: FormationView, state_inbox: int) -> None:
        self.bus, self.keys, self.ids, self.view = bus, keys, ids, view
        self.state_inbox = state_inbox
        self.stack = contextlib.ExitStack()
        self.states: list[Any] = []  # each robot's state publisher (Publisher, or CellPublisher)
        self.logs: list[Publisher] = []
        self.views: list[Publisher] = []
        self.view_due: list[frozenset[int]] = []  # by tick mod stride: the robots (b) that put a view
        self.cells: CellListener | None = None
        self._flat: dict[str, Handle] = {}
        self._inboxes: list[Inbox] = []
        self._stamped: Stamped | None = None
        self._subscribe: Callable[[str], Handle] | None = None

    def declare(
        self,
        soon: Callable[..., None],
        take: Callable[[Received], None],
        perturb: Callable[[int, Any], None],
        now: Callable[[], float],
        poses: np.ndarray,
    ) -> None:
        """Subscriptions first (hear the others before they can see us), then queryables and tokens.
        `take` files received states; `perturb(i, query)` runs on the loop; `poses` (B, 3) place
        the robots in their cells."""
        lockstep = self.view.mode == "lockstep"
        stack = self.stack

        def take_burst(burst: list[Sample]) -> None:
            take((s.key, s.payload, None) for s in burst)

        handoff: Handoff[Sample] = Handoff(soon, capacity=self.state_inbox, consume_all=take_burst)
        stamped = self._stamped = Stamped(now, self.state_inbox)

        def subscribe(key: str) -> Handle:
            if lockstep:  # each burst of states may complete the barrier: to the loop, one wake-up per burst
                return self.bus.subscribe(key, handoff.push)
            if len(self.ids) == 1:  # filed with arrival times (latency measured), taken in at the tick
                return self.bus.subscribe(key, lambda s: stamped.stamp(s.key, s.payload))
            box = self.bus.inbox(key, self.state_inbox)  # many robots: states wait inside Zenoh
            self._inboxes.append(box)
            return box

        self._subscribe = subscribe
        stack.callback(self._close_subscriptions)
        if self.view.cell_m is None:
            self.follow_graph()
            self.states = [self._held(self.bus.publisher(self.keys.state(i), block=lockstep)) for i in self.ids]
        else:
            self.cells = CellListener(lambda c: subscribe(self.keys.cell_states(c)))
            self.cells.follow(self.own_cells(poses))
            self.states = [self._cell_publisher(i, lockstep) for i in self.ids]
        self.logs = [self._held(self.bus.publisher(self.keys.log(i), block=lockstep)) for i in self.ids]
        self.follow_view()
        for i in self.ids:
            self._held(self.bus.queryable(self.keys.agent_perturb(i), _on_loop(soon, perturb, i)))
        for i in self.ids:
            self._held(self.bus.token(self.keys.alive(i)))

    def retune(self, view: FormationView) -> None:
        self.view = view
        if self._subscribe is not None:
            self.follow_graph()
            self.follow_view()

    def follow_graph(self) -> None:
        """Flat keys: a fixed graph's neighbours' state keys only (messages grow with the edges, not
        with N^2); a range graph's every state."""
        if self._subscribe is None or self.view.cell_m is not None:
            return
        if self.view.range is not None or self.view.safety is not None:  # the filter senses every robot
            want = {self.keys.all_states}
        else:
            peers = set().union(*(self.view.potential(i) for i in self.ids))
            want = {self.keys.state(j) for j in peers}
        for key in want - self._flat.keys():
            self._flat[key] = self._subscribe(key)
        for key in set(self._flat) - want:
            self._flat.pop(key).close()

    def follow_view(self) -> None:
        """Past VIEW_BUDGET_HZ: robot i puts its tick-k state on its view key when (k + i) % n == 0
        (n = view_stride), so a host's view puts are spread over the ticks."""
        n = view_stride(self.view.size, self.view.period_s, self.view.mode)
        if n == 1:
            self.view_due = []
            return
        if not self.views:
            self.views = [self._held(self.bus.publisher(self.keys.view(i))) for i in self.ids]
        self.view_due = [frozenset(b for b, i in enumerate(self.ids) if (r + i) % n == 0) for r in range(n)]

    def follow_cells(self, cells: list[Cell]) -> None:
        if self.cells is not None:
            self.cells.follow(cells)

    def own_cells(self, q: np.ndarray) -> list[Cell]:
        """Each robot's cell (cell_of's arithmetic, for all robots at once)."""
        assert self.view.cell_m is not None
        return [(cx, cy) for cx, cy in np.floor(q[:, :2] / self.view.cell_m).astype(np.int64).tolist()]

    def _cell_publisher(self, i: int, block: bool) -> CellPublisher:
        pub = CellPublisher(lambda c: self.bus.publisher(self.keys.cell_state(c, i), block))
        self.stack.callback(pub.close)
        return pub

    def _held(self, h: H) -> H:
        """h, closed with the others."""
        self.stack.callback(h.close)
        return h

    def drain_into(self, take: Callable[[Received], None]) -> None:
        """Realtime: the states that arrived since the last tick, to `take` (one burst per source)."""
        if self._stamped is not None:
            take(self._stamped.drain())
        self._inboxes = [box for box in self._inboxes if not box.closed]
        for box in self._inboxes:
            take((s.key, s.payload, None) for s in box.drain())

    def _close_subscriptions(self) -> None:
        for h in self._flat.values():
            h.close()
        self._flat.clear()
        if self.cells is not None:
            self.cells.close()

    def close(self) -> None:
        self.stack.close()


def _on_loop(soon: Callable[..., None], handler: Callable[..., None], agent: int) -> Callable[[Any], None]:
    return lambda query: soon(handler, agent, query)
