"""The raw baseline: plain zenoh-python on this machine, no swarm code, for every runtime figure's ratio.

swarm bench baseline [all|steps|pingpong|ring] [--points 100@20 500@20 1000@20 200@50] [--seconds 5]
                     [--samples 2000] [--topology peer|router] [--phase aligned|spread]
                     [--subscribe channel|callback|neighbours] [--processes 2] [--json FILE]

steps: N asyncio "agents" at R Hz each, split over two processes (agent i in process i mod 2;
--processes P: over P, 0 for one process per agent, the raw analogue of `swarm launch` without hosts)
connected over tcp/127.0.0.1 with swarm's embedded peer config (no multicast scouting). Each agent
has its own declared publisher and puts a payload of one encoded `AgentState`'s size; its
neighbours are i ± 1 (in the other process: real network traffic) and i ± 2 (the same process).
Their latest states are kept in a dict, by one of:
  channel     one wildcard subscription per process into a Zenoh RingChannel, drained into the
              dict at each tick (no Python on Zenoh's threads; the cheapest measured, default);
  callback    one wildcard subscription per process, its callback storing into the dict;
  neighbours  each agent subscribing to its 4 neighbours' keys, callbacks storing into the dict.
At its tick an agent reads its 4 neighbours' latest states (their put time, for the data age) and
puts its own. Ticks follow swarm's realtime driver: t_k = k * period for every agent at once (as
swarm's agents on the mission clock; --phase spread spreads them over the period); a tick that
starts a whole period late skips those periods and one that ends after t_k + period is a miss.
Measured after a warm-up: steps per second over all the processes, deadline misses (% of the ticks
scheduled), wake-up lateness, neighbour data age, CPU (cores, Zenoh's threads included).

pingpong: two processes, one echoing the other's puts of the same payload size; one-way latency
= round trip / 2, p50 and p99.

ring: raw lockstep, the exchange of thesis-6.4's lockstep run without its law or supervisor: 12
agents on a ring (each coupling with i ± 1), in 12 processes and in one; at tick k every agent
puts its tick-k state and waits for its two neighbours' (blocking receives on Zenoh FIFO
channels, publishers with blocking congestion control); wall time per tick after 200 ticks.

--topology router puts a third process in Zenoh router mode between them (the agents' processes
as its clients): every message then crosses two links.

The workers (`python -m swarm.bench.baseline _steps|_ping|_pong|_ring|_router ...`) import only the
standard library and zenoh. The runtime benchmarks run a short part of this in their own
invocation (swarm/bench/common.py: baseline_steps, baseline_pingpong, baseline_ring).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import queue
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

PEER_CONFIG = Path(__file__).resolve().parent.parent / "zenoh" / "peer.json5"
DEFAULT_POINTS = ("100@20", "500@20", "1000@20", "200@50")
_STAMP = struct.Struct("<d")


# ---------------------------------------------------------------- workers (stdlib + zenoh only)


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


def _worker_main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="python -m swarm.bench.baseline " + argv[0])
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


# ---------------------------------------------------------------- the parent: start workers, collect


class _Child:
    """A worker process; its stdout lines read by a thread so that waiting for one can time out."""

    def __init__(self, kind: str, args: list[str]) -> None:
        cmd = [sys.executable, "-m", "swarm.bench.baseline", kind, *args]
        self.kind = kind
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self.lines: queue.Queue[str | None] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))
        self.lines.put(None)

    def expect(self, tag: str, timeout: float) -> Any:
        """The payload of the next line starting with tag (None for a bare tag)."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                line = self.lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                raise RuntimeError(f"baseline {self.kind}: no {tag} within {timeout:g} s") from None
            if line is None:
                raise RuntimeError(f"baseline {self.kind}: exited ({self.proc.wait()}) before {tag}")
            if line == tag:
                return None
            if line.startswith(tag + " "):
                return json.loads(line[len(tag) + 1 :])

    def send(self, line: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def close(self) -> None:
        try:
            if self.proc.stdin:
                self.proc.stdin.close()
            self.proc.wait(10)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.kill()
            self.proc.wait()


def _free_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _common_args(topology: str, size: int) -> tuple[list[str], list[_Child]]:
    """The workers' shared arguments; a started router (with --topology router)."""
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    args = ["--endpoint", endpoint, "--topology", topology, "--size", str(size)]
    args += ["--prefix", f"baseline/{os.getpid()}/{time.monotonic_ns()}"]
    started: list[_Child] = []
    if topology == "router":
        router = _Child("_router", args)
        started.append(router)
        router.expect("READY", 30.0)
    return args, started


def _run_workers(
    kind: str, args: list[str], processes: int, started: list[_Child], start: Callable[[], str], timeout: float
) -> list[Any]:
    """Start `processes` workers (the first listens), wait until every one is READY, send them the
    start line, and return their RESULTs; every child (those already in `started` too) is closed."""
    try:
        workers = [
            _Child(kind, [*args, "--index", str(i), *(["--listen"] if i == 0 else [])]) for i in range(processes)
        ]
        started += workers
        for w in workers:
            w.expect("READY", 60.0)
        line = start()
        for w in workers:
            w.send(line)
        return [w.expect("RESULT", timeout) for w in workers]
    finally:
        for c in reversed(started):
            c.close()


def payload_size() -> int:
    """Bytes of one encoded AgentState (the parent's only use of swarm code)."""
    from swarm.bench.common import payload_size as size

    return size()


def steps(
    n: int,
    rate: float,
    seconds: float = 5.0,
    warmup: float = 1.0,
    size: int | None = None,
    topology: str = "peer",
    phase: str = "aligned",
    subscribe: str = "channel",
    processes: int = 2,
) -> dict[str, Any]:
    """N agents at rate Hz in `processes` processes over loopback (agent i in process i mod P):
    steps/s, misses, CPU (see the module doc). processes = n: one process per agent."""
    if not 1 <= processes <= n:
        raise ValueError(f"baseline steps: processes must be 1..{n} (the agents), not {processes}")
    size = payload_size() if size is None else size
    args, children = _common_args(topology, size)
    args += ["--n", str(n), "--rate", str(rate), "--seconds", str(seconds), "--warmup", str(warmup)]
    args += ["--phase", phase, "--subscribe", subscribe, "--procs", str(processes)]
    parts = _run_workers(
        "_steps", args, processes, children, lambda: f"START {time.monotonic() + 0.3!r}", warmup + seconds + 60.0
    )
    total = sum(p["steps"] for p in parts)
    misses = sum(p["misses"] for p in parts)
    return {
        "agents": n,
        "rate_hz": rate,
        "processes": processes,
        "topology": topology,
        "phase": phase,
        "subscribe": subscribe,
        "payload_bytes": size,
        "seconds": seconds,
        "steps_per_s": round(total / seconds, 1),
        "target_steps_per_s": round(n * rate, 1),
        "achieved_rate_hz": round(total / seconds / n, 2),
        "deadline_miss_pct": round(100.0 * misses / (n * rate * seconds), 3),  # of the ticks scheduled
        "wake_late_p50_ms": round(max(p["wake_late_p50_ms"] for p in parts), 3),
        "wake_late_p99_ms": round(max(p["wake_late_p99_ms"] for p in parts), 3),
        "nbr_age_p50_ms": round(max(p["nbr_age_p50_ms"] for p in parts), 2),
        "nbr_age_p99_ms": round(max(p["nbr_age_p99_ms"] for p in parts), 2),
        "cpu_cores": round(sum(p["cpu_cores"] for p in parts), 3),
        "cpu_per_agent": round(sum(p["cpu_cores"] for p in parts) / n, 5),
        "msgs_received_per_s": round(sum(p["msgs_received_per_s"] for p in parts), 1),
    }


def pingpong(
    samples: int = 2000, rate: float = 200.0, size: int | None = None, topology: str = "peer"
) -> dict[str, Any]:
    """Raw ping-pong between two processes: one-way (round trip / 2) p50 and p99 of the payload size."""
    size = payload_size() if size is None else size
    args, children = _common_args(topology, size)
    try:
        pong = _Child("_pong", [*args, "--listen"])
        children.append(pong)
        pong.expect("READY", 30.0)
        ping = _Child("_ping", [*args, "--samples", str(samples), "--rate", str(rate)])
        children.append(ping)
        res = ping.expect("RESULT", samples / rate + 60.0)
    finally:
        for c in reversed(children):
            c.close()
    if "error" in res:
        raise RuntimeError(f"baseline pingpong: {res['error']}")
    return {"payload_bytes": size, "topology": topology, "rate_hz": rate} | {
        k: round(v, 4) if isinstance(v, float) else v for k, v in res.items()
    }


def ring(
    n: int = 12, processes: int = 12, ticks: int = 2000, warmup_ticks: int = 200, size: int | None = None
) -> dict[str, Any]:
    """Raw lockstep on a ring of N agents in P processes (agent i in process i mod P), as
    thesis-6.4's 12 robots: wall time per tick, ticks after the first warmup_ticks."""
    if not 1 <= processes <= n:
        raise ValueError(f"baseline ring: processes must be 1..{n} (the agents), not {processes}")
    size = payload_size() if size is None else size
    args, children = _common_args("peer", size)
    args += ["--n", str(n), "--procs", str(processes), "--ticks", str(ticks), "--warmup-ticks", str(warmup_ticks)]
    parts = _run_workers("_ring", args, processes, children, lambda: "START", 120.0 + ticks * 0.05)
    wall = max(p["wall_s"] for p in parts)
    return {
        "agents": n,
        "processes": processes,
        "payload_bytes": size,
        "ticks": ticks,
        "wall_ms_per_tick": round(1e3 * wall / ticks, 4),
        "cpu_cores": round(sum(p["cpu_cores"] for p in parts), 3),
    }


def _point(text: str) -> tuple[int, float]:
    try:
        n, r = text.split("@")
        return int(n), float(r)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not N@RATE (e.g. 1000@20)") from None


def main(argv: list[str]) -> int:
    if argv and argv[0] in WORKERS:
        return _worker_main(argv)
    from swarm.bench.common import machine, write

    p = argparse.ArgumentParser(prog="swarm bench baseline", description=__doc__.split("\n\n")[0])
    p.add_argument("what", nargs="?", default="all", choices=["all", "steps", "pingpong", "ring"])
    p.add_argument("--points", type=_point, nargs="+", default=[_point(x) for x in DEFAULT_POINTS], metavar="N@R")
    p.add_argument("--seconds", type=float, default=5.0, help="measured seconds per steps point (after warm-up)")
    p.add_argument("--warmup", type=float, default=1.0)
    p.add_argument("--samples", type=int, default=2000, help="ping-pong round trips")
    p.add_argument("--ping-rate", type=float, default=200.0)
    p.add_argument("--topology", default="peer", choices=["peer", "router"])
    p.add_argument("--phase", default="aligned", choices=["aligned", "spread"])
    p.add_argument("--subscribe", default="channel", choices=["channel", "callback", "neighbours"])
    p.add_argument("--processes", type=int, default=2, help="steps: agent processes (0: one per agent)")
    p.add_argument("--json")
    a = p.parse_args(argv)
    if a.processes < 0:
        p.error("--processes must be 0 (one per agent) or more")
    size = payload_size()
    result: dict[str, Any] = {"benchmark": "baseline", "machine": machine(), "payload_bytes": size}
    if a.what in ("all", "pingpong"):
        result["pingpong"] = pingpong(a.samples, a.ping_rate, size, a.topology)
        print(f"# pingpong: {result['pingpong']}", flush=True)
    if a.what in ("all", "ring"):
        result["ring"] = [ring(12, procs) for procs in (12, 1)]  # thesis-6.4's lockstep layouts
        print(f"# ring: {result['ring']}", flush=True)
    if a.what in ("all", "steps"):
        result["steps"] = []
        for n, rate in a.points:
            procs = n if a.processes == 0 else min(a.processes, n)
            row = steps(n, rate, a.seconds, a.warmup, size, a.topology, a.phase, a.subscribe, procs)
            result["steps"].append(row)
            print(f"# steps: {row}", flush=True)
        held = [
            r for r in result["steps"] if r["deadline_miss_pct"] < 1.0 and r["achieved_rate_hz"] >= 0.99 * r["rate_hz"]
        ]
        result["held_under_1pct_misses"] = [f"{r['agents']}@{r['rate_hz']:g}" for r in held]
    write(result, a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
