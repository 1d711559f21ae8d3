"""A launch's child processes: one Child per process (its command line, log, exits and restarts),
the restart backoff, which exits are not restarted, and stopping them all in order."""

from __future__ import annotations

import signal
import socket
import subprocess
import time
from dataclasses import dataclass, field
from typing import IO

from swarm.runtime.launch.plan import RESTART_BACKOFF_S

#: Exit codes of ours that mean "stopped as asked".
STOPPED = {0, -signal.SIGTERM, 128 + signal.SIGTERM}
#: Exit codes that are not restarted, and why: the same command line would fail the same way.
NOT_RESTARTED = {2: "its options were refused", 3: "it refused to start"}


def restart_delay_s(k: int, base_s: float = RESTART_BACKOFF_S) -> float:
    """The backoff before restart k (1, 2, ...): base_s, doubling, at most 16 base_s (4 s)."""
    return base_s * 2 ** min(k - 1, 4)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Child:
    name: str
    cmd: list[str]
    proc: subprocess.Popen[bytes]
    log: IO[bytes]
    robots: list[int] = field(default_factory=list)
    expected_stop: bool = False
    restarts: int = 0
    exits: list[int] = field(default_factory=list)
    restart_at: float | None = None  # monotonic time of the restart to come
    given_up: str | None = None  # why it is not restarted (the failure stands)

    def exit_failed(self, rc: int) -> bool:
        if self.name == "supervisor" and rc == 1:
            return False  # a degraded run, written down in summary.json (the launcher's exit follows it)
        return rc not in STOPPED and not (self.expected_stop and rc < 0)

    @property
    def failed(self) -> bool:
        rc = self.proc.poll()
        return rc is not None and self.exit_failed(rc)


def stop_all(children: list[Child], grace_s: float = 15.0) -> None:
    """SIGTERM to the supervisor first (it writes its recording and stops the agents), then the
    agents; the dashboard stops by itself once the supervisor said stop, else it gets SIGTERM."""
    for c in children:
        c.restart_at = None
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
