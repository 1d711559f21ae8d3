"""Route keys (swarm/runtime/bus/routes.py): each concrete key a wildcard subscription hears is declared
once, counted by the subscriptions holding it, undeclared after the last one closes, never while
another subscription that heard it is open; floods stop at the limit."""

from __future__ import annotations

from typing import Any

from swarm.runtime.bus.routes import RouteKeys


class FakeSession:
    def __init__(self) -> None:
        self.live: dict[int, str] = {}
        self.calls: list[tuple[str, str]] = []
        self._next = 0

    def declare(self, key: str) -> int:
        self._next += 1
        self.live[self._next] = key
        self.calls.append(("declare", key))
        return self._next

    def undeclare(self, expr: Any) -> None:
        self.calls.append(("undeclare", self.live.pop(expr)))


def routes(limit: int = 100) -> tuple[RouteKeys, FakeSession]:
    z = FakeSession()
    return RouteKeys(z.declare, z.undeclare, limit), z


def test_keys_heard_are_declared_once_at_settling_and_go_with_the_subscription() -> None:
    r, z = routes()
    a = r.watch()
    for _ in range(3):
        a("k/1")
        a("k/2")
    assert z.calls == []  # nothing on the sample's thread
    r.settle()
    assert sorted(z.live.values()) == ["k/1", "k/2"]
    a("k/1")
    a("k/3")
    r.settle()
    assert sorted(z.live.values()) == ["k/1", "k/2", "k/3"] and len(z.calls) == 3
    r.release(a)
    assert z.live == {} and r.declared == {}


def test_a_key_two_subscriptions_heard_stays_until_both_close() -> None:
    r, z = routes()
    a, b = r.watch(), r.watch()
    a("k/1")
    b("k/1")
    r.settle()
    assert list(z.live.values()) == ["k/1"]
    r.release(a)
    assert list(z.live.values()) == ["k/1"]
    r.release(b)
    assert z.live == {}


def test_a_subscription_that_heard_a_key_not_yet_settled_takes_it_over() -> None:
    r, z = routes()
    a, b = r.watch(), r.watch()
    a("k/1")
    r.settle()
    b("k/1")  # heard, not settled: undeclaring now could drop a sample on its way to b
    r.release(a)
    assert list(z.live.values()) == ["k/1"]
    r.settle()  # b's pending note of the key does not count it twice
    r.release(b)
    assert z.live == {} and z.calls.count(("declare", "k/1")) == 1


def test_a_flood_of_keys_stops_at_the_limit_and_leaves_the_rest_to_slow_routing() -> None:
    r, z = routes(limit=10)
    a = r.watch()
    for i in range(50):
        a(f"k/{i}")
    r.settle()
    assert len(z.live) == 10 and len(r.declared) == 10
    r.release(a)
    assert z.live == {}


def test_a_key_zenoh_refuses_is_left_undeclared() -> None:
    def refuse(key: str) -> int:
        raise ValueError(key)

    r = RouteKeys(refuse, lambda e: None)
    a = r.watch()
    a("k/1")
    r.settle()
    assert r.declared == {}
    r.release(a)


def test_closing_undeclares_everything() -> None:
    r, z = routes()
    a = r.watch()
    a("k/1")
    r.settle()
    r.close()
    assert z.live == {}
