"""Bounded, seeded fuzzing of a real formation: no process dies, drops are counted, memory stays
bounded, and the formation completes its mission about as well as without the fuzzing.

Two `swarm launch thesis-4.4 --mode realtime` runs, one after the other, each joined by a
tests.runtime.garbage fuzzer session on its own loopback endpoint (the supervisor connects to
it; gossip brings it the agents): in the clean run it only listens (--dry), in the other it sends
random and mutated messages of every schema on every key a process listens to for FUZZ_S
seconds (see tests/runtime/garbage.py). The clean run is the yardstick for the final errors.

FUZZ_SEED=N picks another seed; FUZZ_SKIP="deep padded" leaves forms out (to see what else gets
through while one attack is known to).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import psutil  # type: ignore[import-untyped]  # a dependency of rerun-sdk; no stubs installed
import pytest

from swarm.runtime.launch.children import free_port

pytestmark = pytest.mark.process

REPO = Path(__file__).resolve().parents[2]
PY = sys.executable
SCENARIO = "thesis-4.4"
FORMATION = "thesis-4-4"
ROBOTS = 4
DURATION_S = 9.0
FUZZ_S = 5.0
SEED = int(os.environ.get("FUZZ_SEED", "20260"))
SKIP = os.environ.get("FUZZ_SKIP", "").split()
#: Rounds a second; each puts about three messages (a state, and each other key one time in three)
#: and asks one query in eight: ~300 messages/s, ~9 KB each on average (some 64-200 KB).
RATE_HZ = 100.0
#: Since the fuzzer also forges the agents' StateLogs (a third more puts per round), the launcher's
#: growth measured 27.5-30.3 MB (two fresh-clone runs under load) with no step after the first second.
RSS_GROWTH_MB = 40.0
#: ... and after the first second (garbage.WARM_S: a one-time step of ~20 MB is behind it): the
#: four seconds left may add this much. Measured: 0.1-2.3 MB in the supervisor and the agents;
#: 8-11 MB in the launcher while its status Watch kept every event it decoded, 6.1 MB since it keeps
#: only lifecycle and fault kinds, at most 10 000 (the rest: allocator churn from 64-200 KB payloads).
GROWING_MB = 10.0
ERROR_FACTOR = 2.0


class Lines:
    """A child's stdout, line by line, on a thread (so a wait has a timeout)."""

    def __init__(self, proc: subprocess.Popen[bytes]) -> None:
        self.proc = proc
        self.lines: list[str] = []
        self.cond = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for raw in self.proc.stdout:
            with self.cond:
                self.lines.append(raw.decode(errors="replace").rstrip("\n"))
                self.cond.notify_all()
        with self.cond:
            self.lines.append("<eof>")
            self.cond.notify_all()

    def wait(self, prefix: str, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        with self.cond:
            while True:
                for line in self.lines:
                    if line.startswith(prefix):
                        return line
                    if line == "<eof>":
                        raise AssertionError(f"exited (code {self.proc.poll()}) before {prefix!r}: {self.lines}")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"no {prefix!r} within {timeout:g} s: {self.lines}")
                self.cond.wait(left)


def rss_mb(root: psutil.Process) -> dict[str, float]:
    """Resident memory of the launcher and every process under it, by command (agent-2, supervisor...)."""
    out: dict[str, float] = {}
    for p in [root, *root.children(recursive=True)]:
        try:
            cmd = p.cmdline()
            rss = p.memory_info().rss / 2**20
        except psutil.Error:
            continue
        if "agents.robot" in cmd:
            name = f"agent-{cmd[cmd.index('--id') + 1]}"
        elif "agents.supervisor" in cmd:
            name = "supervisor"
        elif p.pid == root.pid:
            name = "launcher"
        else:
            name = f"{' '.join(cmd[1:3])}[{p.pid}]"
        out[name] = rss
    return out


def grown(r: dict[str, Any], since: str) -> dict[str, float]:
    return {k: round(r["rss_after"].get(k, 0.0) - v, 1) for k, v in r[since].items()}


def run(tmp: Path, name: str, dry: bool) -> dict[str, Any]:
    out = tmp / name
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    fuzzer_cmd = [PY, "-m", "tests.runtime.garbage", "fuzz", "--listen", endpoint, "--formation", FORMATION]
    fuzzer_cmd += ["--agents", str(ROBOTS), "--seed", str(SEED), "--seconds", str(FUZZ_S), "--rate", str(RATE_HZ)]
    fuzzer = subprocess.Popen(
        [*fuzzer_cmd, *(["--dry"] if dry else []), *(a for form in SKIP for a in ("--skip", form))],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=(tmp / f"{name}-fuzzer.err").open("wb"),
        stdin=subprocess.DEVNULL,
    )
    lines = Lines(fuzzer)
    launcher = None
    try:
        lines.wait("ready", 30)
        launch = [PY, "-m", "swarm.cli", "launch", SCENARIO, "--mode", "realtime", "--duration", str(DURATION_S)]
        launcher = subprocess.Popen(
            [*launch, "--out", str(out), "--quiet", "--connect", endpoint],
            cwd=REPO,
            stdout=(tmp / f"{name}-launch.log").open("wb"),
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
        )
        root = psutil.Process(launcher.pid)
        lines.wait("fuzzing", 60)
        before = rss_mb(root)
        lines.wait("warm", FUZZ_S + 30)
        warm = rss_mb(root)
        done = lines.wait("done", FUZZ_S + 30)
        after = rss_mb(root)
        report = json.loads(done.removeprefix("done "))
        code = launcher.wait(timeout=DURATION_S + 60)
        assert fuzzer.wait(timeout=30) == 0
    finally:
        for p in (launcher, fuzzer):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    logs = {p.name: p.read_text(errors="replace") for p in sorted((out / "logs").glob("*.log"))}
    summary_path = out / "summary.json"
    return {
        "code": code,
        "launch_log": (tmp / f"{name}-launch.log").read_text(errors="replace"),
        "logs": logs,
        "summary": json.loads(summary_path.read_text()) if summary_path.exists() else None,
        "report": report,
        "rss_before": before,
        "rss_warm": warm,
        "rss_after": after,
    }


def test_fuzzing_a_realtime_formation(tmp_path: Path) -> None:
    clean = run(tmp_path, "clean", dry=True)
    fuzzed = run(tmp_path, "fuzzed", dry=False)
    report = fuzzed["report"]
    growth, clean_growth = grown(fuzzed, "rss_before"), grown(clean, "rss_before")
    growing = grown(fuzzed, "rss_warm")
    print(f"fuzzer: seed {SEED}, {report['messages']} messages in {FUZZ_S:g} s, {report['peers']} peers")
    print("sent:", json.dumps(report["sent"]))
    print("replies:", json.dumps(report["replies"]))
    print("RSS growth while fuzzing [MB]:", growth, "after the first second:", growing, "clean run:", clean_growth)
    for r in (clean, fuzzed):
        assert r["summary"] is not None, r["launch_log"][-3000:]
    cs, fs = clean["summary"], fuzzed["summary"]
    print("dropped by agents:", json.dumps(fs["runtime"]["dropped_by_agents"]))
    print("dropped by supervisor:", json.dumps(fs["runtime"]["dropped_by_supervisor"]))
    print("final errors clean / fuzzed [m]:", cs["metrics"]["final_e_norm_m"], fs["metrics"]["final_e_norm_m"])
    print("stopped:", cs["runtime"]["stopped"], fs["runtime"]["stopped"])
    print("ticks recorded clean / fuzzed:", cs["runtime"]["ticks_recorded"], fs["runtime"]["ticks_recorded"])

    # The clean run is a fair yardstick.
    assert clean["code"] == 0 and cs["runtime"]["stopped"] == "completed", clean["launch_log"][-3000:]
    assert report["peers"] >= ROBOTS + 1, report["peers"]  # the fuzzer reached every process directly
    # No process died or raised (an exception in a callback does not always kill its process).
    assert fuzzed["code"] == 0, fuzzed["launch_log"][-3000:]
    raised = {
        name: text[-2000:] for name, text in fuzzed["logs"].items() if "Traceback" in text or "Exception in" in text
    }
    assert not raised, raised
    # Nothing forged was accepted by a query's answer (a perturbation applied, a reference changed).
    assert report["findings"] == [], report["findings"]
    # Every process counted what it dropped.
    by_agents = fs["runtime"]["dropped_by_agents"]
    assert sorted(by_agents) == [str(i) for i in range(1, ROBOTS + 1)], by_agents
    assert all(sum(counts.values()) > 0 for counts in by_agents.values()), by_agents
    assert sum(fs["runtime"]["dropped_by_supervisor"].values()) > 0, fs["runtime"]["dropped_by_supervisor"]
    # Memory stays bounded: in all, and once the first hostile traffic has been taken in.
    # (Against the clean run's growth over the same window: both include the processes' one-time step
    # as the run starts, ~27 MB per agent and ~77 MB in the supervisor, measured without fuzzing.)
    by_fuzzing = {k: round(v - clean_growth.get(k, 0.0), 1) for k, v in growth.items()}
    assert max(by_fuzzing.values()) < RSS_GROWTH_MB, (growth, clean_growth)
    assert max(growing.values()) < GROWING_MB, growing
    # The formation completed its mission, recorded to the end, and about as well as without the fuzzing.
    assert fs["runtime"]["stopped"] == "completed", fs["runtime"]
    assert fs["runtime"]["ticks_recorded"] >= min(cs["runtime"]["ticks_recorded"], cs["runtime"]["ticks_planned"]) - 2
    for i, (c, f) in enumerate(zip(cs["metrics"]["final_e_norm_m"], fs["metrics"]["final_e_norm_m"], strict=True)):
        assert f <= ERROR_FACTOR * c, (f"robot {i + 1}", f, c)
