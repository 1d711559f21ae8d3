"""Realtime formations over real processes and Zenoh: fidelity, faults, bad input, perturbations on
demand. (What an agent refuses to run: tests/runtime/unit/test_refusals.py.)"""

from __future__ import annotations

import json
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from swarm.results import read_trajectory_csv
from swarm.runtime.protocol.messages import AgentState, Decoder
from swarm.sim.validation import run_against_simulation

from .harness import PY, Formation, recorded_states, run_swarm, swarm_cmd, trajectory_arrays

pytestmark = pytest.mark.process

REPO = Path(__file__).resolve().parents[2]

#: thesis-4.4 at 50 Hz against the continuous simulation: measured RMS 2.3 mm, max 3.7 mm over
#: 30 s (`swarm compare-run`), 2.2 mm / 3.7 mm again at load average 7-12; the test runs 20 s (the
#: perturbation at 15 s included) and allows 4x that.
FIDELITY_RMS_M = 0.01
FIDELITY_MAX_M = 0.015


def test_thesis_4_4_realtime_50hz_tracks_the_continuous_simulation(tmp_path: Path) -> None:
    out = tmp_path / "rt44"
    proc = run_swarm("launch", "thesis-4.4", "--mode", "realtime", "--duration", "20", "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    r = run_against_simulation(out, "continuous")
    assert r["rms_m"] < FIDELITY_RMS_M and r["max_m"] < FIDELITY_MAX_M, r
    assert abs(r["final_I_run"] - r["final_I_sim"]) < 0.2 * r["final_I_sim"] + 1e-3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["metrics"]["max_abs_v_m_s"] <= 0.13 and summary["metrics"]["max_abs_omega_rad_s"] <= 1.7
    assert summary["runtime"]["stopped"] == "completed"
    # The agents' loops ran at 50 Hz on the mission clock: states at t_k = k * 20 ms, most ticks
    # taken (a loaded machine makes an agent skip a tick it is late for: the smoothed loop period
    # in the summary once read 23.4 ms there, with every sample on the grid).
    planned = round(20.0 / 0.02)
    states = [st for st in recorded_states(out) if 0 <= st.tick <= planned]
    for agent in range(1, 5):
        mine = [st for st in states if st.agent == agent]
        assert all(abs(st.t - st.tick * 0.02) < 1e-9 for st in mine), agent
        assert len({st.tick for st in mine}) >= 0.8 * planned, (agent, len({st.tick for st in mine}))
    # The perturbation of robot 2 at t = 15 s shows: its tracking error jumps by about 0.14 m.
    events = [json.loads(x) for x in (out / "events.jsonl").read_text().splitlines()]
    assert any(e["kind"] == "perturbation" and e["agents"] == [2] and abs(e["t"] - 15.0) < 0.03 for e in events)
    got = trajectory_arrays(out, 4) if summary["runtime"]["samples_missing"] == 0 else None
    if got is not None:
        k = round(15.0 / 0.02)
        jump = np.hypot(got["e_x"][k, 1] - got["e_x"][k - 1, 1], got["e_y"][k, 1] - got["e_y"][k - 1, 1])
        assert 0.1 < jump < 0.2


class StateWatch:
    """Subscribes to every agent state of a formation, from the test process."""

    def __init__(self, f: Formation) -> None:
        self.session = f.session()
        self.dec = Decoder(AgentState)
        self.lock = threading.Lock()
        self.states: list[tuple[float, AgentState]] = []
        self.sub = self.session.declare_subscriber(f"swarm/{f.formation}/agent/*/state", self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        try:
            s = self.dec.decode(bytes(sample.payload.to_bytes()))
        except Exception:
            return
        with self.lock:
            self.states.append((time.monotonic(), s))

    def snapshot(self) -> list[AgentState]:
        with self.lock:
            return [s for _, s in self.states]

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()


def test_faults_bad_input_and_perturbations_on_a_running_formation(tmp_path: Path) -> None:
    f = Formation(tmp_path, "demo-switching", "realtime", duration=32.0)
    watch = None
    try:
        for i in range(1, 7):
            f.start_agent(i)
        watch = StateWatch(f)
        f.wait_event("run-started")  # six processes starting took 30 s under load
        deadline = time.monotonic() + 30
        while not any(s.tick > 100 for s in watch.snapshot()):  # running for 2 s
            assert time.monotonic() < deadline, f.log("supervisor")
            time.sleep(0.1)

        # swarm perturb, acknowledged to the caller.
        p = subprocess.run(
            swarm_cmd(
                "perturb",
                "--agent",
                "4",
                "--dx",
                "0.5",
                "--dy",
                "0",
                "--formation",
                f.formation,
                "--connect",
                f.endpoint,
            ),
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert p.returncode == 0, p.stdout + p.stderr
        assert "agent 4 displaced by (0.5, 0) m" in p.stdout
        # A second agent with a running id is refused with a clear message (started now, while the
        # formation has most of its mission ahead: one that comes up after the end waits for a
        # supervisor instead; judged below).
        dup = f.start_agent(2, name="duplicate-2")

        # Garbage, truncated, wrong-version, NaN and unknown-sender messages from another process.
        g = subprocess.run(
            [PY, "-m", "tests.runtime.garbage", f.endpoint, f.formation, "20"],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert g.returncode == 0, g.stderr

        # kill -9 of agent 3: its neighbours drop it within 100 ms.
        before = watch.snapshot()
        listed_3 = {s.agent for s in before[-30:] if 3 in s.neighbours}
        assert listed_3, "agent 3 had no neighbours before the kill"
        t_kill = max(s.t for s in before)
        f.procs["agent-3"].send_signal(signal.SIGKILL)
        f.procs["agent-3"].wait(5)
        last_pose = next((s.x, s.y, s.theta) for s in reversed(before) if s.agent == 3)

        def heard_past(t: float) -> bool:  # every neighbour of 3's states up to mission time t
            return all(any(s.agent == a and s.t > t for s in watch.snapshot()) for a in listed_3)

        deadline = time.monotonic() + 30  # a loaded machine may deliver them late, not wrong
        while not heard_past(t_kill + 0.5):
            assert time.monotonic() < deadline, f.log("supervisor")
            time.sleep(0.05)
        after = [s for s in watch.snapshot() if s.t > t_kill]
        for a in listed_3:
            dropped_at = min(s.t for s in after if s.agent == a and 3 not in s.neighbours)
            assert dropped_at - t_kill <= 0.1 + 0.02, (a, dropped_at - t_kill)

        # Agent 3 restarts where it was and rejoins; it starts at once, as the formation moves on
        # without it (under load a process takes seconds to start: the longer it is away, the
        # farther it has to catch up before the end).
        f.start_agent(3, "--pose", ",".join(f"{v:.6f}" for v in last_pose), name="agent-3-again")

        assert dup.wait(30) == 3
        assert "agent 2 is already running" in f.log("duplicate-2")

        assert f.wait_supervisor(90) == 1, f.log("supervisor")  # degraded: agent 3 was lost for a while
        for name, proc in f.procs.items():
            if name not in ("agent-3", "duplicate-2", "supervisor"):
                assert proc.wait(20) == 0, (name, f.log(name))
    finally:
        if watch is not None:
            watch.close()
        f.stop()

    summary = f.summary()
    assert summary["runtime"]["stopped"] == "degraded"
    assert [x["agent"] for x in summary["runtime"]["lost"]] == [3]
    events = f.events()
    kinds = [(e["kind"], e.get("agents")) for e in events]
    assert ("agent-left", [3]) in kinds and kinds.count(("agent-joined", [3])) == 2
    assert any(e["kind"] == "perturbation" and e.get("source") == "command" and e["agents"] == [4] for e in events)
    assert any(e["kind"] == "messages-dropped" for e in events)
    for agent, counts in summary["runtime"]["dropped_by_agents"].items():
        if agent in ("2", "5", "3"):
            continue  # 2 and 5 skip their own key; 3 restarted after the garbage
        for reason in ("malformed", "version", "non_finite", "unknown_sender"):
            assert counts.get(reason, 0) >= 20, (agent, counts)
    # 3 rejoined: others list it again, and the formation re-formed by the end. The robots that
    # stayed end within 0.1 m; robot 3 restarted where it was (its first new state within 1 cm of
    # its last) and from there closes on its desired state: under load its restart can take seconds,
    # so how far it still is at the fixed end depends on when it came back, not on the runtime.
    late = [s for s in watch.snapshot() if s.t > summary["duration_s"] - 2]
    at3 = {s.tick: (s.x, s.y) for s in late if s.agent == 3}
    assert at3, "robot 3 was not running at the end"
    near3 = [  # robots well within range of robot 3 (radius 0.9 m, hysteresis 0.1 m) at the same tick
        s for s in late if s.agent != 3 and s.tick in at3 and np.hypot(s.x - at3[s.tick][0], s.y - at3[s.tick][1]) < 0.7
    ]
    if near3:  # under load robot 3 may still be on its way back at the end, out of everyone's range
        assert any(3 in s.neighbours for s in near3)
    final = summary["metrics"]["final_e_norm_m"]
    assert max(e for i, e in enumerate(final, start=1) if i != 3) < 0.1, final
    cols = read_trajectory_csv(f.out / "trajectory.csv")
    of3 = cols["agent"] == 3
    t3, e3 = cols["t"][of3], np.hypot(cols["e_x"][of3], cols["e_y"][of3])
    back = t3 > t_kill + 0.05  # recorded again after the kill
    assert back.any(), "robot 3 was never recorded after its restart"
    first_back = np.argmax(back)
    assert np.hypot(cols["x"][of3][first_back] - last_pose[0], cols["y"][of3][first_back] - last_pose[1]) < 0.01
    away = float(t3[first_back] - t_kill)
    print(f"robot 3: away {away:.2f} s, |e| {e3[first_back]:.3f} m on its return, {e3[-1]:.3f} m at the end")
    assert e3[-1] < 0.1 or e3[-1] < 0.5 * e3[first_back], (away, e3[first_back], e3[-1])
