"""Route keys: the concrete keys a session hears through wildcard subscriptions, declared to Zenoh.

Zenoh keeps a sample's route (which subscriptions and peers it goes to) only for a key it has a
resource for. A state key heard through a wildcard subscription (a cell's
`swarm/<f>/cell/<cx>/<cy>/agent/*/state`, every agent's `agent/*/state`, `agent/*/log`) has none,
so each such sample is routed afresh by walking the key tree: `Resource::get_matches` and key
intersections under `route_data` took ~70 % of a host's Zenoh receive threads in perf's profile
(1000 robots in 8 hosts, cells). A key the receiving session has declared
(`Session.declare_keyexpr`) has a resource, and its route is kept as for a subscription to the
concrete key itself.

So each wildcard subscription notes the new keys it hears (a set lookup per sample, on whichever
thread takes the sample in), a thread of the session's declares them every SETTLE_S, and a key is
undeclared when the last subscription that heard it closes, after it: a key is never undeclared
while a sample on it may still be on its way to a subscription, and Zenoh adds a subscription
declared later to the resources already declared. A subscription notes at most LIMIT keys and a
session declares at most LIMIT: made-up keys flooding a wildcard are routed the slow way, never
piling up.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

#: Most keys one subscription notes, and one session declares (a host of 125 robots in cells hears
#: a few hundred at a time).
LIMIT = 8192
#: How often new keys are declared [s].
SETTLE_S = 0.25


class Heard:
    """The keys one wildcard subscription has heard."""

    def __init__(self) -> None:
        self.keys: set[str] = set()  # heard (the per-sample check)
        self.new: list[str] = []  # heard, not yet settled
        self.held: set[str] = set()  # declared and counted for this subscription

    def __call__(self, key: str) -> None:
        """Called for each sample (any thread; set and list operations are atomic under the GIL)."""
        if key not in self.keys and len(self.keys) < LIMIT:
            self.keys.add(key)
            self.new.append(key)


class RouteKeys:
    """The keys one session declared, each counted by the open subscriptions that heard it."""

    def __init__(self, declare: Callable[[str], Any], undeclare: Callable[[Any], None], limit: int = LIMIT) -> None:
        self._declare, self._undeclare, self.limit = declare, undeclare, limit
        self.declared: dict[str, list[Any]] = {}  # key -> [its key expression, subscriptions holding it]
        self._watches: list[Heard] = []
        self._lock = threading.Lock()

    def watch(self) -> Heard:
        heard = Heard()
        with self._lock:
            self._watches.append(heard)
        return heard

    def settle(self) -> None:
        """Declare the keys heard since the last call."""
        with self._lock:
            for heard in self._watches:
                new, heard.new = heard.new, []  # a key heard meanwhile goes to the fresh list
                for key in new:
                    if key in heard.held:  # taken over from a closed subscription
                        continue
                    entry = self.declared.get(key)
                    if entry is not None:
                        entry[1] += 1
                    elif len(self.declared) < self.limit:
                        try:
                            self.declared[key] = [self._declare(key), 1]
                        except Exception:  # a key Zenoh will not declare is routed the slow way
                            continue
                    else:
                        continue
                    heard.held.add(key)

    def release(self, heard: Heard) -> None:
        """A subscription closed (after Zenoh undeclared it): its keys go when no other holds them."""
        with self._lock:
            self._watches.remove(heard)
            for key in heard.held:
                entry = self.declared[key]
                entry[1] -= 1
                if entry[1] > 0:
                    continue
                # One that heard it but has not settled it yet takes it over (no undeclaring under it).
                heir = next((w for w in self._watches if key in w.keys and key not in w.held), None)
                if heir is not None:
                    entry[1] = 1
                    heir.held.add(key)
                else:
                    del self.declared[key]
                    self._undeclare(entry[0])
            heard.held.clear()

    def close(self) -> None:
        with self._lock:
            for expr, _ in self.declared.values():
                self._undeclare(expr)
            self.declared.clear()
            self._watches.clear()


class Settler:
    """Runs RouteKeys.settle every SETTLE_S on a daemon thread until stopped."""

    def __init__(self, routes: RouteKeys, period_s: float = SETTLE_S) -> None:
        self._routes, self._period_s = routes, period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="swarm-route-keys", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(self._period_s):
            self._routes.settle()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join()
