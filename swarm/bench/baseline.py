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

The workers (swarm/bench/baseline_workers.py) import only the standard library and zenoh; this
parent only the payload's size and the report's writer of swarm's. The runtime benchmarks run a
short part of this in their own invocation (swarm/bench/raw.py: baseline_steps, baseline_pingpong,
baseline_ring).
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from swarm.bench.common import machine, payload_size, write

DEFAULT_POINTS = ("100@20", "500@20", "1000@20", "200@50")


# ---------------------------------------------------------------- the parent: start workers, collect


class _Child:
    """A worker process; its stdout lines read by a thread so that waiting for one can time out."""

    def __init__(self, kind: str, args: list[str]) -> None:
        cmd = [sys.executable, "-m", "swarm.bench.baseline_workers", kind, *args]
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
