"""Timing drivers on a fake clock: deadline misses and catch-up after a stall, exactly."""

from __future__ import annotations

import asyncio

from swarm.runtime.clock import MissionClock, VirtualClock
from swarm.runtime.node.drivers import RealtimeDriver


def run_driver(
    work: dict[int, float], period: float = 0.1, last: int = 12, phase: float = 0.0, released: list[float] | None = None
) -> tuple[list[int], list[float], int]:
    clock = VirtualClock(start=100.0)
    mission = MissionClock(clock.now)
    mission.set_origin(0.0)
    ticks: list[int] = []
    held: list[float] = []
    stop = asyncio.Event()

    def step(k: int, t: float) -> None:
        assert abs(t - k * period) < 1e-12
        if released is not None:
            released.append(mission.now())
        ticks.append(k)
        clock.advance(work.get(k, 0.01))  # this tick's compute time
        if k >= last:
            stop.set()

    driver = RealtimeDriver(clock, mission, lambda: period, step, held.append, phase)
    clock.run(driver.run(stop))
    return ticks, held, driver.misses


def test_on_time_ticks_miss_nothing() -> None:
    ticks, held, misses = run_driver({})
    assert ticks == list(range(13)) and held == [] and misses == 0


def test_a_stall_is_one_late_tick_then_whole_periods_held_and_skipped() -> None:
    # Tick 5 takes 0.35 s: it ends 0.25 s after its deadline (one miss); tick 6 would start 0.25 s
    # late, so periods 6 and 7 are skipped (two misses, the robots hold their input for 0.2 s) and
    # the driver resumes on the grid at tick 8.
    ticks, held, misses = run_driver({5: 0.35})
    assert ticks == [0, 1, 2, 3, 4, 5, 8, 9, 10, 11, 12]
    assert len(held) == 1 and abs(held[0] - 0.2) < 1e-12
    assert misses == 3


def test_a_tick_overrunning_less_than_a_period_is_one_miss_and_no_skip() -> None:
    ticks, held, misses = run_driver({3: 0.15})
    assert ticks == list(range(13)) and held == [] and misses == 1


def test_the_first_tick_is_the_next_one_on_the_grid() -> None:
    clock = VirtualClock(start=5.0)
    mission = MissionClock(clock.now)
    mission.set_origin(2.34)  # mission time 2.34 s now
    driver = RealtimeDriver(clock, mission, lambda: 0.1, lambda k, t: None, lambda s: None)
    assert driver.first_tick() == 24


def test_a_phase_releases_each_tick_that_fraction_of_a_period_after_t_k_with_t_k_itself() -> None:
    released: list[float] = []
    ticks, held, misses = run_driver({}, phase=0.25, released=released)
    assert ticks == list(range(13)) and held == [] and misses == 0
    assert max(abs(r - (k + 0.25) * 0.1) for k, r in zip(ticks, released, strict=True)) < 1e-9


def test_with_a_phase_the_deadline_is_a_period_after_the_release() -> None:
    # Released at t_k + 0.05 s: a tick of 0.09 s ends 0.04 s past t_k + period, but within a period
    # of its release (no miss); one of 0.11 s is past it (one miss, and no period skipped).
    assert run_driver({3: 0.09}, phase=0.5)[2] == 0
    ticks, held, misses = run_driver({3: 0.11}, phase=0.5)
    assert ticks == list(range(13)) and held == [] and misses == 1
    ticks, held, misses = run_driver({5: 0.35}, phase=0.5)  # the stall above, as it plays with a phase
    assert ticks == [0, 1, 2, 3, 4, 5, 8, 9, 10, 11, 12] and misses == 3


def test_with_a_phase_the_first_tick_is_the_next_release() -> None:
    clock = VirtualClock(start=5.0)
    mission = MissionClock(clock.now)
    mission.set_origin(2.34)  # tick 23 is released at 2.30 + 0.075 = 2.375 s: still ahead
    assert RealtimeDriver(clock, mission, lambda: 0.1, lambda k, t: None, lambda s: None, 0.75).first_tick() == 23


def test_the_lockstep_barrier_waits_on_the_node_s_clock_and_gives_up_on_a_silent_peer() -> None:
    """Robot 3 never sends its tick-4 state: the barrier waits the peer timeout of virtual time (no
    wall time), counts it as peer_timeout, and awaits nothing after; robot 2's state crosses it off."""
    from swarm.runtime.node.barrier import Barrier
    from swarm.runtime.protocol.cadence import PEER_TIMEOUT_S
    from swarm.runtime.protocol.messages import AgentState

    clock = VirtualClock(start=50.0)
    drops: list[str] = []
    barrier = Barrier(clock, [1], drops.append)

    async def tick() -> None:
        barrier.expect(4, 0, {2, 3})
        state = AgentState(agent=2, seq=9, tick=4, t=0.08, x=0, y=0, theta=0, e_x=0, e_y=0, theta_e=0)
        asyncio.get_running_loop().call_soon(barrier.arrived, state)
        await barrier.wait(0.02)

    clock.run(tick())
    assert clock.now() - 50.0 == PEER_TIMEOUT_S and drops == ["peer_timeout"] and barrier.waiting is None


def test_a_stop_releases_the_barrier_at_once() -> None:
    from swarm.runtime.node.barrier import Barrier

    clock = VirtualClock(start=0.0)
    drops: list[str] = []
    barrier = Barrier(clock, [1], drops.append)

    async def tick() -> None:
        barrier.expect(0, 0, {2})
        asyncio.get_running_loop().call_later(0.5, barrier.release)
        await barrier.wait(0.02)

    clock.run(tick())
    assert clock.now() == 0.5 and drops == []
