"""Real processes over real Zenoh sessions on 127.0.0.1, for the integration tests.

`Lifecycle` hears a formation's lifecycle events (swarm.runtime.protocol.messages.LIFECYCLE): subscribe
first, then start what publishes them; tests wait on those events, not on log text. Run as
`python -m tests.runtime.harness KIND [--connect EP] [--zenoh-config F] [--formation F]` it waits
for one event and exits 0 (1 on timeout), for tests whose processes live in other namespaces.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from swarm.results import read_trajectory_csv
from swarm.runtime.bus.zenoh_bus import ZenohBus, zenoh_config
from swarm.runtime.launch.children import free_port
from swarm.runtime.launch.status import Watch
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import AgentState, Decoder, Event

PY = sys.executable
#: What the supervisor logged before it published lifecycle events; the fallback of `Lifecycle.wait`.
LOG_TEXT = {"run-started": "run starts"}


def swarm_cmd(*args: str) -> list[str]:
    return [PY, "-m", "swarm.cli", *args]


def run_swarm(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(swarm_cmd(*args), capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


#: How long an event may trail its supervisor's log line (under two busy loops beside the suite,
#: "run-started" once had not arrived when "run starts" was in the log).
EVENT_AFTER_LOG_S = 10.0


class Lifecycle:
    """A formation's lifecycle events as they arrive. By default it listens on its own loopback
    endpoint: a process started with `--connect lifecycle.endpoint` (a supervisor, or `swarm
    launch`, which hands it on to its supervisor) reaches it before publishing anything.
    With `connect` (and a config file) it joins an existing network instead."""

    def __init__(self, formation: str, connect: Sequence[str] = (), config: str | None = None) -> None:
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        listen = None if config else ([] if connect else [self.endpoint])
        self.bus = ZenohBus(zenoh_config(config, list(connect), listen))
        self.watch = Watch(self.bus, Keys(formation))

    def wait(
        self,
        kind: str,
        timeout: float = 90.0,
        *,
        who: str | None = None,
        log: Path | None = None,
        alive: Callable[[], bool] = lambda: True,
    ) -> Event | None:
        """The first event of `kind` (for "ready": from `who`, default the supervisor), waiting up to
        `timeout` while alive(). Fallback until every supervisor publishes the event: its log line
        (LOG_TEXT) in `log`, then None is returned. AssertionError if neither comes."""
        who = who or ("supervisor" if kind == "ready" else None)

        def seen() -> bool:
            if kind == "ready" and who == "supervisor" and self.watch.supervisor_ready():
                return True
            if self.watch.find(kind, who) is not None:
                return True
            text = LOG_TEXT.get(kind)
            return bool(text and log and log.exists() and text in log.read_text(errors="replace"))

        assert self.watch.wait(seen, timeout, alive), f"no {kind!r} event within {timeout:g} s"
        # Seen in the log first (a loaded machine wrote the line before the event arrived): the
        # event itself is on its way.
        self.watch.wait(lambda: self.watch.find(kind, who) is not None, EVENT_AFTER_LOG_S, alive)
        return self.watch.find(kind, who)

    def close(self) -> None:
        self.bus.close()

    def __enter__(self) -> Lifecycle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Formation:
    """A supervisor and agents started by hand (so a test can kill, restart and interfere)."""

    def __init__(
        self,
        tmp: Path,
        scenario: str,
        mode: str = "realtime",
        duration: float = 20.0,
        formation: str = "t",
        extra: tuple[str, ...] = (),
    ) -> None:
        self.tmp = tmp
        self.scenario = scenario
        self.formation = formation
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.out = tmp / "run"
        self.logs = tmp / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.lifecycle = Lifecycle(formation)
        sup = self.start(
            "supervisor",
            [
                *(PY, "-m", "agents.supervisor", scenario, "--mode", mode, "--duration", str(duration)),
                *("--out", str(self.out), "--listen", self.endpoint, "--connect", self.lifecycle.endpoint),
                *("--formation", formation, *extra),
            ],
        )
        watch = self.lifecycle.watch  # a supervisor that exits at once is the test's to check
        watch.wait(watch.supervisor_ready, 60, keep_going=lambda: sup.poll() is None)

    def start(self, name: str, cmd: list[str]) -> subprocess.Popen[bytes]:
        log = (self.logs / f"{name}.log").open("ab")
        p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        self.procs[name] = p
        return p

    def agent_cmd(self, i: int, *extra: str) -> list[str]:
        return [
            *(PY, "-m", "agents.robot", self.scenario, "--id", str(i)),
            *("--connect", self.endpoint, "--formation", self.formation, *extra),
        ]

    def start_agent(self, i: int, *extra: str, name: str | None = None) -> subprocess.Popen[bytes]:
        return self.start(name or f"agent-{i}", self.agent_cmd(i, *extra))

    def wait_event(self, kind: str, timeout: float = 90.0) -> Event | None:
        """Until the supervisor publishes `kind` (e.g. "run-started": every agent joined)."""
        sup = self.procs["supervisor"]
        return self.lifecycle.wait(kind, timeout, log=self.logs / "supervisor.log", alive=lambda: sup.poll() is None)

    def session(self) -> zenoh.Session:
        return zenoh.open(zenoh_config(None, [self.endpoint], []))

    def log(self, name: str) -> str:
        return (self.logs / f"{name}.log").read_text(errors="replace")

    def wait_supervisor(self, timeout: float) -> int:
        return self.procs["supervisor"].wait(timeout=timeout)

    def stop(self) -> None:
        terminate(self.procs.values())
        self.lifecycle.close()

    def summary(self) -> dict[str, Any]:
        return json.loads((self.out / "summary.json").read_text())

    def events(self) -> list[dict[str, Any]]:
        return [json.loads(line) for line in (self.out / "events.jsonl").read_text().splitlines() if line]


def terminate(procs: Iterable[subprocess.Popen[Any]]) -> None:
    """SIGTERM to every process still running, then wait up to 15 s for each; kill what is left."""
    listed = list(procs)
    for p in listed:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in listed:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def child_processes(pid: int) -> dict[int, list[str]]:
    """The direct children of process `pid` (Linux /proc): pid -> command line."""
    found: dict[int, list[str]] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid == pid:
                found[int(d.name)] = (d / "cmdline").read_bytes().decode(errors="replace").split("\0")[:-1]
        except (OSError, IndexError, ValueError):
            continue
    return found


def recorded_states(run_dir: Path) -> list[AgentState]:
    """Every state the supervisor recorded, as it arrived, from the run's stream (all segments)."""
    from swarm.runtime.recording.stream import read_frames, segment_paths

    decoder = Decoder(AgentState)
    states = []
    for _, path in segment_paths(run_dir / "stream"):
        for kind, payload in read_frames(path):
            if kind == "S":
                states.append(decoder.decode(payload))
    return states


def trajectory_arrays(run_dir: Path, n: int) -> dict[str, np.ndarray]:
    """trajectory.csv as (T, N) arrays (requires every sample present)."""
    cols = read_trajectory_csv(run_dir / "trajectory.csv")
    t_count = len(cols["t"]) // n
    return {k: v.reshape(t_count, n) for k, v in cols.items()}


def main(argv: Sequence[str] | None = None) -> int:
    """Wait for one lifecycle event of a formation (exit 0), or time out (exit 1)."""
    p = argparse.ArgumentParser(prog="python -m tests.runtime.harness")
    p.add_argument("kind", help="a lifecycle event, e.g. run-started")
    p.add_argument("--formation", default="demo")
    p.add_argument("--connect", action="append", default=[])
    p.add_argument("--zenoh-config")
    p.add_argument("--timeout", type=float, default=120.0)
    args = p.parse_args(argv)
    with Lifecycle(args.formation, args.connect, args.zenoh_config) as lifecycle:
        try:
            ev = lifecycle.wait(args.kind, args.timeout)
        except AssertionError as exc:
            print(exc, flush=True)
            return 1
    print(f"event {args.kind}: {ev}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


def launch_watched(
    out: Path, formation: str, *args: str, timeout: float = 120.0
) -> tuple[subprocess.Popen[str], Lifecycle]:
    """`swarm launch ARGS --out OUT --quiet`, watched from its own endpoint; returns once its run
    started (the caller closes the Lifecycle). If it never starts, the launch is killed."""
    lifecycle = Lifecycle(formation)
    launch = subprocess.Popen(
        swarm_cmd("launch", *args, "--out", str(out), "--quiet", "--connect", lifecycle.endpoint),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        lifecycle.wait("run-started", timeout, log=out / "logs" / "supervisor.log", alive=lambda: launch.poll() is None)
    except BaseException:
        launch.kill()
        launch.wait()
        lifecycle.close()
        raise
    return launch, lifecycle


@contextmanager
def launched(
    out: Path, formation: str, *args: str, timeout: float = 120.0
) -> Iterator[tuple[subprocess.Popen[str], Lifecycle]]:
    """`launch_watched` for a block: at its end the Lifecycle is closed, and a launch still running
    (the block failed before it exited) is killed."""
    launch, lifecycle = launch_watched(out, formation, *args, timeout=timeout)
    try:
        yield launch, lifecycle
    finally:
        lifecycle.close()
        if launch.poll() is None:
            launch.kill()
            launch.wait()
