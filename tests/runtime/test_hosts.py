"""Several agents per process, over real processes and Zenoh: a host frozen by SIGSTOP (its session
and token stay up, its robots fall silent). Hosts and single-robot nodes in lockstep: tests/runtime/
unit/test_lockstep_equals_discrete.py; a host's bad --agents: tests/runtime/unit/test_cli_errors.py."""

from __future__ import annotations

from pathlib import Path

import pytest

from .harness import PY, Formation

pytestmark = pytest.mark.process


def test_a_stalled_host_s_robots_are_dropped_by_their_neighbours_within_the_data_age(tmp_path: Path) -> None:
    """thesis-4.4 (all-to-all, 50 Hz) in two hosts; host-b (robots 3, 4) is frozen (SIGSTOP) for
    1.5 s. Robots 1 and 2 couple with 3 and 4 before, and from no later than the data-age limit
    (--max-age, 0.25 s) after the last state 3 and 4 published, until they are back."""
    import signal
    import time

    from .harness import recorded_states

    max_age, period = 0.25, 0.02
    f = Formation(tmp_path, "thesis-4.4", "realtime", duration=6.0)
    try:
        common = ["thesis-4.4", "--connect", f.endpoint, "--formation", f.formation, "--max-age", str(max_age)]
        f.start("host-a", [PY, "-m", "agents.host", *common, "--agents", "1,2"])
        b = f.start("host-b", [PY, "-m", "agents.host", *common, "--agents", "3,4"])
        assert f.wait_event("run-started") is not None, f.log("supervisor")
        time.sleep(2.0)
        b.send_signal(signal.SIGSTOP)
        time.sleep(1.5)
        b.send_signal(signal.SIGCONT)
        assert f.wait_supervisor(120) in (0, 1), f.log("supervisor")
    finally:
        f.stop()
    states = sorted(recorded_states(f.out), key=lambda s: (s.agent, s.t))
    of = {a: [s for s in states if s.agent == a and s.tick >= 0] for a in (1, 2, 3, 4)}
    t3 = [s.t for s in of[3]]
    gaps = [(a, b) for a, b in zip(t3, t3[1:], strict=False) if b - a > 1.0]
    assert len(gaps) == 1, gaps  # the stall, as the recording shows it
    last, back = gaps[0]
    for a in (1, 2):
        before = [s for s in of[a] if s.t <= last - max_age]
        during = [s for s in of[a] if last + max_age + period < s.t < back]
        assert before and all({3, 4} <= set(s.neighbours) for s in before[-10:]), a
        assert during, f"robot {a} did not tick while host-b was stopped"
        assert not any({3, 4} & set(s.neighbours) for s in during), [(s.t, s.neighbours) for s in during[:5]]
