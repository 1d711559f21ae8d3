"""`swarm launch`: the supervisor and N agent processes on this host, with a live status table.

Children are plain subprocesses (never a fork of a process with an open Zenoh session). Each
logs to DIR/logs/. Ctrl-C or SIGTERM stops them all (the supervisor writes its recording
first); the launcher exits non-zero if any child failed.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import zenoh

from swarm.runtime.keys import Keys
from swarm.runtime.messages import Decoder, Dropped, Metrics
from swarm.runtime.transport import zenoh_config
from swarm.scenario import Scenario

#: Exit codes of ours that mean "stopped as asked".
_STOPPED = {0, -signal.SIGTERM, 128 + signal.SIGTERM}


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Child:
    name: str
    proc: subprocess.Popen[bytes]
    log: IO[bytes]
    expected_stop: bool = False

    @property
    def failed(self) -> bool:
        rc = self.proc.poll()
        return rc is not None and rc not in _STOPPED and not (self.expected_stop and rc < 0)


@dataclass
class LaunchResult:
    returncode: int
    out_dir: Path
    summary: dict[str, Any] | None
    failures: list[str] = field(default_factory=list)


class StatusBoard:
    """Latest metrics from the supervisor, rendered as a small table."""

    def __init__(self, keys: Keys, session: zenoh.Session) -> None:
        self._dec = Decoder(Metrics)
        self.latest: Metrics | None = None
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(keys.metrics, self._on)

    def _on(self, sample: Any) -> None:
        try:
            m = self._dec.decode(bytes(sample.payload.to_bytes()))
        except Dropped:
            return
        with self._lock:
            self.latest = m

    def render(self, n: int, mode: str, wall_s: float) -> str:
        with self._lock:
            m = self.latest
        if m is None:
            return f"[{wall_s:6.1f} s] waiting for {n} agents to join..."
        bar_w = 30
        filled = int(bar_w * m.progress)
        head = (
            f"[{wall_s:6.1f} s] t = {m.t:7.2f} s  alive {len(m.alive)}/{n}  edges {len(m.edges)}  "
            f"components {m.components}  I = {m.I:.3g}  V = {m.V:.3g}"
        )
        if mode == "lockstep":
            head += f"\n  [{'#' * filled}{'.' * (bar_w - filled)}] {100 * m.progress:5.1f}%"
        rows = ["  agent  |e| [m]    loop [Hz]  misses  nbr age [ms]"]
        for a in range(1, n + 1):
            key = str(a)
            period = m.loop_period_s.get(key, 0.0)
            rate = f"{1 / period:9.1f}" if period > 0 else "        -"
            status = "" if a in m.alive else "  (down)"
            rows.append(
                f"  {a:5d}  {m.e_norm.get(key, float('nan')):9.4f}  {rate}  "
                f"{m.deadline_misses.get(key, 0):6d}  {1e3 * m.nbr_age_max_s.get(key, 0.0):12.1f}{status}"
            )
        if m.dropped:
            rows.append(f"  dropped messages: {m.dropped}")
        return head + "\n" + "\n".join(rows)

    def close(self) -> None:
        self._sub.undeclare()


def launch(
    scenario_path: Path,
    scenario: Scenario,
    *,
    mode: str,
    out_dir: Path,
    dt: float | None = None,
    duration: float | None = None,
    agents: list[int] | None = None,
    allow: tuple[str, ...] = (),
    status: bool = True,
    status_every_s: float = 1.0,
    extra_supervisor_args: tuple[str, ...] = (),
    extra_agent_args: tuple[str, ...] = (),
    dashboard: list[str] | None = None,
    hosts: int = 0,
) -> LaunchResult:
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    logs = out_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    py = sys.executable
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    common = ["--formation", scenario.formation]
    sup_cmd = [
        py,
        "-m",
        "agents.supervisor",
        str(scenario_path),
        "--mode",
        mode,
        "--out",
        str(out_dir),
        "--listen",
        endpoint,
        *common,
        *extra_supervisor_args,
    ]
    if dt is not None:
        sup_cmd += ["--dt", str(dt)]
    if duration is not None:
        sup_cmd += ["--duration", str(duration)]
    if allow:
        sup_cmd += ["--allow", *allow]
    children: list[Child] = []

    def start(name: str, cmd: list[str]) -> Child:
        fh = (logs / f"{name}.log").open("wb")
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env, stdin=subprocess.DEVNULL)
        child = Child(name, proc, fh)
        children.append(child)
        return child

    stop_requested = threading.Event()

    def on_signal(signum: int, frame: Any) -> None:
        stop_requested.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    session = None
    board = None
    t_start = time.monotonic()
    try:
        supervisor = start("supervisor", sup_cmd)
        time.sleep(0.3)
        if dashboard is not None:
            start("dashboard", [py, "-m", "agents.dashboard", "--connect", endpoint, *common, *dashboard])
        ids = agents or list(range(1, scenario.size + 1))
        if hosts > 0:  # several robots per process: `swarm host --agents a-b`
            chunks = [ids[k::hosts] for k in range(hosts)]
            for k, chunk in enumerate(c for c in chunks if c):
                cmd = [
                    py,
                    "-m",
                    "agents.host",
                    str(scenario_path),
                    "--agents",
                    ",".join(map(str, chunk)),
                    "--connect",
                    endpoint,
                    *common,
                    *extra_agent_args,
                ]
                if allow:
                    cmd += ["--allow", *allow]
                start(f"host-{k + 1}", cmd)
        else:
            for i in ids:
                cmd = [
                    py,
                    "-m",
                    "agents.robot",
                    str(scenario_path),
                    "--id",
                    str(i),
                    "--connect",
                    endpoint,
                    *common,
                    *extra_agent_args,
                ]
                if allow:
                    cmd += ["--allow", *allow]
                start(f"agent-{i}", cmd)
        if status:
            session = zenoh.open(zenoh_config(None, [endpoint], []))
            board = StatusBoard(Keys(scenario.formation), session)
        tty = sys.stdout.isatty()
        last_print = 0.0
        lines = 0
        while supervisor.proc.poll() is None and not stop_requested.is_set():
            if any(c.failed for c in children if c is not supervisor):
                break
            now = time.monotonic()
            if board is not None and now - last_print >= status_every_s:
                text = board.render(scenario.size, mode, now - t_start)
                if tty and lines:
                    sys.stdout.write(f"\x1b[{lines}F\x1b[J")
                print(text, flush=True)
                lines = text.count("\n") + 1
                last_print = now
            time.sleep(0.05)
        if board is not None:
            print(board.render(scenario.size, mode, time.monotonic() - t_start), flush=True)
    finally:
        _stop_all(children)
        if board is not None:
            board.close()
        if session is not None:
            session.close()
        for s, h in old.items():
            signal.signal(s, h)
    failures = [
        f"{c.name} exited with {c.proc.returncode} (log: {logs / (c.name + '.log')})" for c in children if c.failed
    ]
    summary_path = out_dir / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else None
    rc = 1 if failures else (130 if stop_requested.is_set() else 0)
    if summary is None and rc == 0:
        failures.append("the supervisor wrote no summary.json")
        rc = 1
    return LaunchResult(rc, out_dir, summary, failures)


def _stop_all(children: list[Child], grace_s: float = 15.0) -> None:
    """SIGTERM to the supervisor first (it writes its recording and stops the agents), then the
    agents; the dashboard stops by itself once the supervisor said stop, else it gets SIGTERM."""
    for c in children:
        if c.name == "dashboard" or c.proc.poll() is not None:
            continue
        c.expected_stop = True
        c.proc.send_signal(signal.SIGTERM)
        if c.name == "supervisor":
            try:
                c.proc.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                pass
    for c in children:
        if c.name == "dashboard" and c.proc.poll() is None:
            try:
                c.proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                c.expected_stop = True
                c.proc.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for c in children:
        try:
            c.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            c.proc.kill()
            c.proc.wait()
        c.log.close()
