"""The raw baseline's worker processes: plain zenoh-python, the standard library and no swarm code.

python -m swarm.bench.baseline_workers _steps|_ping|_pong|_ring|_router --endpoint E --prefix P --size B ...

Each says READY on stdout once it is connected, waits for the parent's start line on stdin, and
says RESULT {json} when done; swarm/bench/baseline.py starts them, gives the start and collects
the results (what each measures: its module docstring).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import struct
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

PEER_CONFIG = Path(__file__).resolve().parent.parent / "zenoh" / "peer.json5"
_STAMP = struct.Struct("<d")


def _open(mode: str, listen: Sequence[str] | None, connect: Sequence[str]) -> Any:
    """A plain Zenoh session from swarm's embedded peer config (no multicast), loopback endpoints."""
    import zenoh

    conf = zenoh.Config.from_file(str(PEER_CONFIG))
    conf.insert_json5("mode", json.dumps(mode))
    if listen is not None:
        conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return zenoh.open(conf)


def _session_for(a: argparse.Namespace) -> Any:
    if a.topology == "router":
        return _open("client", [], [a.endpoint])
    return _open("peer", [a.endpoint], []) if a.listen else _open("peer", None, [a.endpoint])


def _pct(xs: list[float], q: float) -> float | None:
    if not xs:
        return None
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * (len(xs) - 1) + 0.5))]


def _say(tag: str, payload: object = None) -> None:
    print(tag if payload is None else f"{tag} {json.dumps(payload)}", flush=True)


def _handshake(session: Any, prefix: str, me: int, procs: int) -> str | None:
    """Say READY once this process has heard every other worker process (their declarations, made
    before their hellos, came first), then return the parent's start line (None: it gave up)."""
    others: set[str] = set()
    heard = threading.Event()

    def on_hello(s: Any) -> None:
        who = str(s.key_expr).rsplit("/", 1)[-1]
        if who != str(me):
            others.add(who)
            if len(others) >= procs - 1:
                heard.set()

    hello_sub = session.declare_subscriber(f"{prefix}/hello/*", on_hello)
    hello = session.declare_publisher(f"{prefix}/hello/{me}")
    start_line: list[str] = []
    reader = threading.Thread(target=lambda: start_line.append(sys.stdin.readline()), daemon=True)
    reader.start()
    said = False
    while reader.is_alive():
        hello.put(b"hi")
        if (heard.is_set() or procs == 1) and not said:
            _say("READY")
            said = True
        reader.join(0.05)
    hello_sub.undeclare()
    return start_line[0] if start_line and start_line[0] else None


def _worker_steps(a: argparse.Namespace) -> int:
    n, rate, me, procs = a.n, a.rate, a.index, a.procs
    period = 1.0 / rate
    mine = [i for i in range(n) if i % procs == me]
    session = _session_for(a)
    keys = [f"{a.prefix}/s/{i}" for i in range(n)]
    latest: dict[str, bytes] = {}
    received = [0]

    def on_state(s: Any) -> None:
        latest[str(s.key_expr)] = s.payload.to_bytes()
        received[0] += 1

    subs = []
    if a.subscribe == "callback":
        subs.append(session.declare_subscriber(f"{a.prefix}/s/*", on_state))
    if a.subscribe == "channel":
        import zenoh

        subs.append(session.declare_subscriber(f"{a.prefix}/s/*", zenoh.handlers.RingChannel(4 * n)))
        try_recv = subs[-1].try_recv

        def drain() -> None:
            while (s := try_recv()) is not None:
                latest[str(s.key_expr)] = s.payload.to_bytes()
                received[0] += 1

    else:

        def drain() -> None:
            pass

    nbrs: dict[int, list[str]] = {}
    for i in mine:
        nbrs[i] = [keys[j] for j in sorted({(i + d) % n for d in (-2, -1, 1, 2)} - {i})]
        if a.subscribe == "neighbours":
            subs += [session.declare_subscriber(k, on_state) for k in nbrs[i]]
    pubs = {i: session.declare_publisher(keys[i]) for i in mine}
    pad = bytes(max(0, a.size - _STAMP.size))

    start = _handshake(session, a.prefix, me, procs)
    if start is None or not start.startswith("START "):  # the parent gave up: no run
        session.close()
        return 1
    t0 = float(start.split()[1])
    w0, w1 = t0 + a.warmup, t0 + a.warmup + a.seconds

    steps = [0]
    misses = [0]
    late: list[float] = []
    ages: list[float] = []
    window: dict[str, float] = {}

    async def agent(i: int) -> None:
        pub, mine_nbrs = pubs[i], nbrs[i]
        phase = (i / n) * period if a.phase == "spread" else 0.0
        k = 0
        loop = asyncio.get_running_loop()
        while True:
            t_k = t0 + phase + k * period
            if t_k >= w1:
                return
            delay = t_k - loop.time()
            if delay > 0:
                await asyncio.sleep(delay)
            now = time.monotonic()
            counted = t_k >= w0
            if now - t_k >= period:
                skipped = int((now - t_k) // period)
                if counted:
                    misses[0] += skipped
                k += skipped
                t_k += skipped * period
            drain()
            oldest = 0.0
            for key in mine_nbrs:
                b = latest.get(key)
                if b is not None:
                    oldest = max(oldest, now - _STAMP.unpack_from(b)[0])
            pub.put(_STAMP.pack(time.monotonic()) + pad)
            if counted:
                steps[0] += 1
                late.append(now - t_k)
                ages.append(oldest)
                if time.monotonic() > t_k + period:
                    misses[0] += 1
            k += 1

    async def meter() -> None:
        loop = asyncio.get_running_loop()
        await asyncio.sleep(max(0.0, w0 - loop.time()))
        window.update(cpu0=time.process_time(), rx0=received[0], m0=time.monotonic())
        await asyncio.sleep(max(0.0, w1 - loop.time()))
        window.update(cpu1=time.process_time(), rx1=received[0], m1=time.monotonic())

    async def run() -> None:
        await asyncio.gather(meter(), *(agent(i) for i in mine))

    asyncio.run(run())
    wall = window["m1"] - window["m0"]
    for s in subs:
        s.undeclare()
    for p in pubs.values():
        p.undeclare()
    session.close()
    _say(
        "RESULT",
        {
            "agents": len(mine),
            "steps": steps[0],
            "misses": misses[0],
            "seconds": a.seconds,
            "cpu_cores": (window["cpu1"] - window["cpu0"]) / wall,
            "msgs_received_per_s": (window["rx1"] - window["rx0"]) / wall,
            "wake_late_p50_ms": 1e3 * (_pct(late, 0.5) or 0.0),
            "wake_late_p99_ms": 1e3 * (_pct(late, 0.99) or 0.0),
            "nbr_age_p50_ms": 1e3 * (_pct(ages, 0.5) or 0.0),
            "nbr_age_p99_ms": 1e3 * (_pct(ages, 0.99) or 0.0),
        },
    )
    return 0


def _worker_pong(a: argparse.Namespace) -> int:
    session = _session_for(a)
    pub = session.declare_publisher(f"{a.prefix}/pong")
    sub = session.declare_subscriber(f"{a.prefix}/ping", lambda s: pub.put(s.payload))
    _say("READY")
    sys.stdin.read()  # until the parent closes it
    sub.undeclare()
    session.close()
    return 0


def _worker_ping(a: argparse.Namespace) -> int:
    session = _session_for(a)
    got = threading.Event()
    sub = session.declare_subscriber(f"{a.prefix}/pong", lambda s: got.set())
    pub = session.declare_publisher(f"{a.prefix}/ping")
    body = bytes(a.size)
    deadline = time.monotonic() + 20.0
    answered = 0
    while answered < 20:  # the link is up and warm: 20 answered pings
        if time.monotonic() > deadline:
            _say("RESULT", {"error": "no pong within 20 s"})
            return 1
        got.clear()
        pub.put(body)
        answered += got.wait(0.2)
    rtts: list[float] = []
    cpu0, m0 = time.process_time(), time.monotonic()
    for _ in range(a.samples):
        got.clear()
        t0 = time.perf_counter()
        pub.put(body)
        if got.wait(1.0):
            rtts.append(time.perf_counter() - t0)
        time.sleep(1.0 / a.rate)
    cpu = (time.process_time() - cpu0) / (time.monotonic() - m0)
    sub.undeclare()
    session.close()
    rtt50, rtt99 = _pct(rtts, 0.5), _pct(rtts, 0.99)
    _say(
        "RESULT",
        {
            "samples": len(rtts),
            "lost": a.samples - len(rtts),
            "rtt_p50_ms": 1e3 * rtt50 if rtt50 is not None else None,
            "rtt_p99_ms": 1e3 * rtt99 if rtt99 is not None else None,
            "p50_ms": 0.5e3 * rtt50 if rtt50 is not None else None,
            "p99_ms": 0.5e3 * rtt99 if rtt99 is not None else None,
            "ping_cpu_cores": cpu,
        },
    )
    return 0


def _worker_ring(a: argparse.Namespace) -> int:
    """Raw lockstep: N agents on a ring, agent i in process i mod P. At tick k each process puts
    its agents' tick-k states, then waits for every tick-k state its agents couple with (i ± 1):
    blocking receives on one FIFO channel per key, no Python thread, no event loop."""
    import zenoh

    n, me, procs = a.n, a.index, a.procs
    mine = [i for i in range(n) if i % procs == me]
    need = sorted({(i + d) % n for i in mine for d in (-1, 1)})
    session = _session_for(a)
    subs = {j: session.declare_subscriber(f"{a.prefix}/r/{j}", zenoh.handlers.FifoChannel(1024)) for j in need}
    block = zenoh.CongestionControl.BLOCK
    pubs = [session.declare_publisher(f"{a.prefix}/r/{i}", congestion_control=block) for i in mine]
    tick = struct.Struct("<q")
    pad = bytes(max(0, a.size - tick.size))
    start = _handshake(session, a.prefix, me, procs)
    if start is None or not start.startswith("START"):  # the parent gave up: no run
        session.close()
        return 1
    last = dict.fromkeys(need, -1)
    warm, total = a.warmup_ticks, a.warmup_ticks + a.ticks
    t0 = cpu0 = 0.0
    for k in range(total):
        if k == warm:
            t0, cpu0 = time.perf_counter(), time.process_time()
        body = tick.pack(k) + pad
        for pub in pubs:
            pub.put(body)
        for j in need:
            sub = subs[j]
            while last[j] < k:
                last[j] = tick.unpack_from(sub.recv().payload.to_bytes())[0]
    wall = time.perf_counter() - t0
    cpu = (time.process_time() - cpu0) / wall
    for sub in subs.values():
        sub.undeclare()
    session.close()
    _say("RESULT", {"agents": len(mine), "ticks": a.ticks, "wall_s": wall, "cpu_cores": cpu})
    return 0


def _worker_router(a: argparse.Namespace) -> int:
    session = _open("router", [a.endpoint], [])
    _say("READY")
    sys.stdin.read()
    session.close()
    return 0


WORKERS = {
    "_steps": _worker_steps,
    "_ping": _worker_ping,
    "_pong": _worker_pong,
    "_router": _worker_router,
    "_ring": _worker_ring,
}


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="python -m swarm.bench.baseline_workers " + argv[0])
    p.add_argument("--endpoint", required=True)
    p.add_argument("--topology", default="peer", choices=["peer", "router"])
    p.add_argument("--listen", action="store_true", help="peer: listen on --endpoint (else connect to it)")
    p.add_argument("--prefix", required=True)
    p.add_argument("--size", type=int, required=True)
    p.add_argument("--n", type=int, default=0)
    p.add_argument("--rate", type=float, default=200.0)
    p.add_argument("--index", type=int, default=0)
    p.add_argument("--procs", type=int, default=2)
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--warmup", type=float, default=1.0)
    p.add_argument("--samples", type=int, default=2000)
    p.add_argument("--phase", default="aligned", choices=["aligned", "spread"])
    p.add_argument("--subscribe", default="channel", choices=["channel", "callback", "neighbours"])
    p.add_argument("--ticks", type=int, default=2000)
    p.add_argument("--warmup-ticks", type=int, default=200)
    return WORKERS[argv[0]](p.parse_args(argv[1:]))


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
