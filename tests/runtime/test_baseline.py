"""The raw baseline's workers run and report over real Zenoh sessions (the figures themselves are
benchmarks, swarm/bench/baseline.py: only bounds that a working exchange always meets are checked)."""

from __future__ import annotations

import pytest

from swarm.bench.baseline import ring, steps


@pytest.mark.process
def test_the_raw_ring_completes_its_ticks_in_one_and_in_several_processes() -> None:
    """A lost or unanswered state would hold a tick until the workers time out (seconds)."""
    for procs in (1, 3):
        r = ring(6, procs, ticks=60, warmup_ticks=10)
        assert (r["agents"], r["processes"], r["ticks"]) == (6, procs, 60)
        assert 0 < r["wall_ms_per_tick"] < 500, r


@pytest.mark.process
def test_raw_steps_one_process_per_agent_put_every_tick() -> None:
    """Four agents at 20 Hz in four processes: each steps at about its rate and what it puts
    reaches the other processes (at 50 ms a period, even a loaded machine keeps half of it)."""
    n, rate = 4, 20.0
    r = steps(n, rate, seconds=1.0, warmup=0.5, processes=n)
    assert r["processes"] == n
    assert r["achieved_rate_hz"] >= 0.5 * rate, r
    assert r["msgs_received_per_s"] >= 0.5 * n * (n - 1) * rate, r  # each put is heard by 3 other processes


def test_bad_process_counts_are_refused() -> None:
    with pytest.raises(ValueError, match="processes must be"):
        ring(4, 5)
    with pytest.raises(ValueError, match="processes must be"):
        steps(4, 20.0, processes=0)
