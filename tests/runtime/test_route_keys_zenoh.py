"""Route keys over real Zenoh sessions (swarm/runtime/bus/routes.py): with the keys a wildcard
subscription hears declared by the receiving session, every sample still arrives, in order, at
an inbox and at a callback subscription, at one declared later, and at one left open when another
closes; closing undeclares them."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import pytest

from swarm.runtime.bus import Sample
from swarm.runtime.bus.zenoh_bus import ZenohBus, zenoh_config
from swarm.runtime.launch.children import free_port

pytestmark = pytest.mark.process

KEYS = [f"swarm/rk/cell/{c}/0/agent/{i}/state" for c in range(3) for i in range(1, 5)]
WILD = "swarm/rk/cell/*/0/agent/*/state"


def wait_for(cond: Callable[[], bool], timeout_s: float = 30.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


class Collected:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.got: dict[str, list[int]] = {}

    def add(self, s: Sample) -> None:
        with self.lock:
            self.got.setdefault(s.key, []).append(int(s.payload))

    def last(self) -> dict[str, int]:
        with self.lock:
            return {k: v[-1] for k, v in self.got.items()}


def test_every_sample_arrives_while_the_receiver_declares_and_undeclares_the_keys_it_hears() -> None:
    port = free_port()
    rx = ZenohBus(zenoh_config(None, [], [f"tcp/127.0.0.1:{port}"]))
    tx = ZenohBus(zenoh_config(None, [f"tcp/127.0.0.1:{port}"], []))
    try:
        pubs = {k: tx.publisher(k, block=True) for k in KEYS}
        first, second = Collected(), Collected()
        box = rx.inbox(WILD)
        drained: list[Sample] = []
        sub = rx.subscribe(WILD, first.add)
        seq = 0

        def put_round() -> int:
            nonlocal seq
            seq += 1
            for p in pubs.values():
                p.put(str(seq).encode())
            return seq

        def arrived(c: Collected, n: int) -> bool:
            drained.extend(box.drain())
            return c.last() == {k: n for k in KEYS}

        def heard_a_round() -> bool:  # the first rounds may go out before the keys are routed
            n = put_round()
            return wait_for(lambda: arrived(first, n), 1.0)

        assert wait_for(heard_a_round, 60.0), "the subscriber never heard every key"
        assert wait_for(lambda: sorted(rx._routes.declared) == sorted(KEYS)), rx._routes.declared.keys()
        for _ in range(50):
            put_round()
        assert wait_for(lambda: arrived(first, seq))
        later = rx.subscribe(WILD, second.add)  # declared after the keys were
        start = put_round()
        for _ in range(50):
            put_round()
        assert wait_for(lambda: arrived(second, seq))
        sub.close()  # the keys stay declared for `later`
        for _ in range(50):
            put_round()
        assert wait_for(lambda: arrived(second, seq))
        assert sorted(rx._routes.declared) == sorted(KEYS)
        for key in KEYS:
            seen = first.got[key]
            assert seen == list(range(seen[0], seen[0] + len(seen))), key  # no gap, no repeat
            assert second.got[key] == list(range(start, seq + 1)), key
        by_key: dict[str, list[int]] = {}
        for s in drained:
            by_key.setdefault(s.key, []).append(int(s.payload))
        for key in KEYS:
            assert by_key[key] == list(range(by_key[key][0], seq + 1)), key
        later.close()
        box.close()
        assert rx._routes.declared == {}
    finally:
        tx.close()
        rx.close()
