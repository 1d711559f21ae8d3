"""kill -9 of the supervisor of a running realtime formation, over real processes and Zenoh.

What must hold across processes: the recording up to the kill is on disk (the stream), `swarm
recover` rebuilds the results from it ("aborted", the supervisor died) and `swarm report` reads
them; the agents run on for their grace period, then halt their robots (v = omega = 0, still
publishing) and say so; a new supervisor started against the running formation adopts it, the run
ends "completed" in two segments and the formation converges again. (The same over the in-memory
bus, in detail: tests/runtime/unit/test_adoption_in_memory.py.)
"""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarm.results import read_trajectory_csv
from swarm.runtime.bus import Sample
from swarm.runtime.bus.zenoh_bus import ZenohBus, zenoh_config
from swarm.runtime.launch.children import free_port
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import AgentState, Decoder, Dropped, Event
from swarm.runtime.recording.stream import last_run
from swarm.scenario import load_scenario
from swarm.sim import simulate

from .harness import PY, Formation, swarm_cmd

pytestmark = pytest.mark.process

SCENARIO = "thesis-4.4"
N = 4
DURATION_S = 20.0
KILL_AT_S = 3.0  # mission time at which the supervisor is killed
GRACE_S = 2.0  # the agents' supervisor grace period (SWARM_SUPERVISOR_GRACE)
#: Then they wait this long for a new supervisor (SWARM_ORPHAN_TIMEOUT): a deadline, never waited
#: out here; under load, `swarm recover` and the new supervisor's start took over 30 s together.
ORPHAN_S = 90.0
FLUSH_S = 0.5  # the supervisor's stream flush interval (swarm.runtime.recording.stream.FLUSH_S)


class Listen:
    """Every agent state and event of the formation, heard from the test process. Its session
    listens and connects to both the supervisor's endpoint and the lifecycle listener's (which
    outlives the supervisor), so gossip keeps it linked to the agents after the kill."""

    def __init__(self, f: Formation) -> None:
        keys = Keys(f.formation)
        conf = zenoh_config(None, [f.endpoint, f.lifecycle.endpoint], [f"tcp/127.0.0.1:{free_port()}"])
        self.bus = ZenohBus(conf)
        self.lock = threading.Lock()
        self.states: list[AgentState] = []
        self.events: list[Event] = []
        self._state, self._event = Decoder(AgentState), Decoder(Event)
        self.bus.subscribe(keys.all_states, self._on_state)
        self.bus.subscribe(keys.events, self._on_event)

    def _on_state(self, s: Sample) -> None:
        try:
            msg = self._state.decode(s.payload)
        except Dropped:
            return
        with self.lock:
            self.states.append(msg)

    def _on_event(self, s: Sample) -> None:
        try:
            ev = self._event.decode(s.payload)
        except Dropped:
            return
        with self.lock:
            self.events.append(ev)

    def of(self, kind: str) -> list[Event]:
        with self.lock:
            return [e for e in self.events if e.kind == kind]

    def snapshot(self) -> list[AgentState]:
        with self.lock:
            return list(self.states)

    def latest_t(self) -> float:
        return max((s.t for s in self.snapshot()), default=-1.0)

    def close(self) -> None:
        self.bus.close()


def wait_for(condition: Any, timeout_s: float, what: str, f: Formation) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            logs = "\n".join(f"--- {name}\n{f.log(name)[-2000:]}" for name in f.procs)
            raise AssertionError(f"{what}: not within {timeout_s:g} s\n{logs}")
        time.sleep(0.05)


def supervisor_cmd(f: Formation) -> list[str]:
    """The first supervisor's command line (tests/runtime/harness.py), to start it again."""
    return [
        *(PY, "-m", "agents.supervisor", SCENARIO, "--mode", "realtime", "--duration", str(DURATION_S)),
        *("--out", str(f.out), "--listen", f.endpoint, "--connect", f.lifecycle.endpoint),
        *("--formation", f.formation),
    ]


def recover_out(out: Path) -> tuple[str, dict[str, Any]]:
    """`swarm recover OUT` if the CLI has it, else swarm.runtime.recording.recovery.recover in this process."""
    p = subprocess.run(swarm_cmd("recover", str(out)), capture_output=True, text=True, timeout=60)
    if p.returncode == 2 and "invalid choice" in p.stderr:
        from swarm.runtime.recording.recovery import recover

        return "in-process (no `swarm recover` yet)", recover(out)
    assert p.returncode in (0, 2) and (out / "summary.json").exists(), p.stdout + p.stderr  # 2: "aborted"
    return "swarm recover", json.loads((out / "summary.json").read_text())


@pytest.mark.slow
def test_kill_9_of_the_supervisor_then_a_new_one_adopts_the_formation(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SWARM_SUPERVISOR_GRACE", str(GRACE_S))
    monkeypatch.setenv("SWARM_ORPHAN_TIMEOUT", str(ORPHAN_S))
    began = time.monotonic()
    f = Formation(tmp_path, SCENARIO, "realtime", duration=DURATION_S)
    listen = None
    try:
        listen = Listen(f)
        agents = [f.start_agent(i) for i in range(1, N + 1)]
        f.wait_event("run-started", 60)
        wait_for(lambda: listen.latest_t() >= KILL_AT_S, 30, "the formation running", f)

        # kill -9: no exit path at all.
        f.procs["supervisor"].send_signal(signal.SIGKILL)
        assert f.procs["supervisor"].wait(10) == -signal.SIGKILL
        killed_t = listen.latest_t()
        killed_at = time.monotonic()

        # The recording up to the kill is on disk: stream segment 1, without an end.
        assert not (f.out / "summary.json").exists()
        [seg] = last_run(f.out / "stream", f.formation)
        assert seg.number == 1 and seg.stopped is None
        on_disk = [Decoder(AgentState).decode(p) for kind, p in seg.frames if kind == "S"]
        assert {s.agent for s in on_disk} == set(range(1, N + 1))
        assert max(s.t for s in on_disk) >= killed_t - FLUSH_S - 0.5, (max(s.t for s in on_disk), killed_t)

        # What recover and report get to read: the run directory as the kill left it (recovered
        # below, once the new supervisor is on its way: under load it takes seconds).
        copy = tmp_path / "recovered"
        shutil.copytree(f.out, copy)

        # The agents carry on for their grace period, then halt their robots and say so.
        wait_for(lambda: len({a for e in listen.of("robots-halted") for a in e.agents}) == N, 30, "robots halted", f)
        halted = listen.of("robots-halted")
        grace = float(listen.of("supervisor-lost")[0].detail["grace_s"])
        assert all(grace <= e.detail["after_s"] < grace + 1.0 for e in halted), (grace, halted)
        assert all(p.poll() is None for p in agents)
        halted_t = max(e.t for e in halted)
        time.sleep(1.0)  # a second of halted robots
        states = listen.snapshot()
        drove = [s for s in states if killed_t < s.t < min(e.t for e in halted) - 0.1]
        stood = [s for s in states if s.t > halted_t + 0.05]
        assert {s.agent for s in drove} == set(range(1, N + 1)) and all(s.v != 0.0 for s in drove)
        assert {s.agent for s in stood} == set(range(1, N + 1)), "no states while halted"
        assert all(s.v == 0.0 and s.omega == 0.0 for s in stood)
        resumed_at_least = max(s.t for s in stood)

        # A new supervisor, same command line, against the running formation: it adopts it.
        sup2 = f.start("supervisor-2", supervisor_cmd(f))
        assert time.monotonic() - killed_at < grace + ORPHAN_S

        # recover writes the results from the stream on disk, and report reads them.
        recovering = time.monotonic()
        how, recovered = recover_out(copy)
        recovered_in = time.monotonic() - recovering
        rt = recovered["runtime"]
        assert rt["stopped"] == "aborted" and rt["reason"] == "supervisor died" and rt["segments"] == 1, (how, rt)
        assert rt["ticks_recorded"] * 0.02 >= killed_t - FLUSH_S - 0.5, (rt["ticks_recorded"], killed_t)
        report = subprocess.Popen(swarm_cmd("report", str(copy)), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        rc = sup2.wait(DURATION_S + 30)
        assert rc == 0, f.log("supervisor-2")
        for i, a in enumerate(agents, 1):
            assert a.wait(20) == 0, (i, f.log(f"agent-{i}"))
        out, _ = report.communicate(timeout=120)
        assert report.returncode == 0, out
        assert "stopped aborted" in (copy / "report" / "report.md").read_text()
    finally:
        if listen is not None:
            listen.close()
        f.stop()
    wall = time.monotonic() - began

    summary = f.summary()
    rt = summary["runtime"]
    assert rt["stopped"] == "completed" and rt["segments"] == 2, rt
    assert rt["adopted_at_t"] >= resumed_at_least - 0.1 and rt["lost"] == [], rt
    [gap] = rt["unsupervised"]  # from the last state on disk to the adoption: nobody recorded it
    assert gap["from_t"] <= killed_t and gap["to_t"] == rt["adopted_at_t"], gap
    kinds = [e["kind"] for e in f.events()]
    assert kinds.count("run-started") == 1 and kinds.count("supervisor-adopted") == 1
    # The recording is the whole run: segment 1 from the stream, segment 2 from the new supervisor.
    cols = read_trajectory_csv(f.out / "trajectory.csv")
    for i in range(1, N + 1):
        t = np.sort(cols["t"][cols["agent"] == i])
        assert t[0] < 1.0 and t[-1] > DURATION_S - 0.5, (i, t[0], t[-1])
        assert np.any((t > 0.5) & (t < killed_t - FLUSH_S - 0.5)) and np.any(t > rt["adopted_at_t"] + 1.0)
    # The robots stood still through the gap, then the formation converged again: the final errors
    # are near a clean run's at the same time.
    final = np.asarray(summary["metrics"]["final_e_norm_m"], dtype=float)
    clean_run = simulate(load_scenario(SCENARIO).replace(duration_s=DURATION_S))
    clean = np.hypot(clean_run.e[-1, :, 0], clean_run.e[-1, :, 1])
    print(
        f"wall {wall:.1f} s; recovered in {recovered_in:.1f} s ({how}); killed at {killed_t:.2f} s, halted at"
        f" {halted_t:.2f} s, adopted at {rt['adopted_at_t']:.2f} s; final |e| {final} (clean {clean})"
    )
    assert np.all(final < 2 * clean + 0.02), (final, clean)
