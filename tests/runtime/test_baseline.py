"""The raw baseline's workers run and report over real Zenoh sessions (figures are not checked:
they are benchmarks, swarm/bench/baseline.py)."""

from __future__ import annotations

import pytest

from swarm.bench.baseline import ring, steps


def test_the_raw_ring_completes_its_ticks_in_one_and_in_several_processes() -> None:
    for procs in (1, 3):
        r = ring(6, procs, ticks=60, warmup_ticks=10)
        assert (r["agents"], r["processes"], r["ticks"]) == (6, procs, 60)
        assert r["wall_ms_per_tick"] > 0


def test_raw_steps_one_process_per_agent_put_every_tick() -> None:
    r = steps(4, 20.0, seconds=1.0, warmup=0.5, processes=4)
    assert r["processes"] == 4
    assert r["steps_per_s"] > 0 and r["msgs_received_per_s"] > 0


def test_bad_process_counts_are_refused() -> None:
    with pytest.raises(ValueError, match="processes must be"):
        ring(4, 5)
    with pytest.raises(ValueError, match="processes must be"):
        steps(4, 20.0, processes=0)
