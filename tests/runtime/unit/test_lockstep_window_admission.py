"""Lockstep windows run ahead of the tick in progress: the supervisor admits every state of a
granted tick however far its time is past the tick in progress, and none of a tick not granted."""

from __future__ import annotations

from swarm.runtime.protocol.intake import WINDOW_S, StateIntake
from swarm.runtime.protocol.messages import AgentState
from swarm.runtime.supervisor.state import RunState, SupervisorOptions
from swarm.scenario import load_scenario

DT = 0.01


def state_at(tick: int, seq: int) -> AgentState:
    pose = {"x": 0.0, "y": 0.0, "theta": 0.0, "e_x": 0.0, "e_y": 0.0, "theta_e": 0.0}
    return AgentState(agent=1, seq=seq, tick=tick, t=tick * DT, **pose)


def test_a_granted_tick_more_than_the_window_ahead_of_the_tick_in_progress_is_admitted() -> None:
    s = load_scenario("thesis-4.3.1").replace(dt_s=DT)
    run = RunState(s, "lockstep", SupervisorOptions())
    run.issued_k, run.done_k = 384, 40  # a window of 256 granted when tick 128 completed, and so on
    intake = StateIntake(run.keys, s.size)
    ahead = state_at(383, seq=1)
    assert ahead.t - run.mission_time() > WINDOW_S  # 3.4 s past the tick in progress: a granted one
    assert intake.admit(ahead, run.latest_allowed_t(), run.issued_k)
    assert not intake.admit(state_at(385, seq=2), run.latest_allowed_t(), run.issued_k)  # not granted
    assert intake.inbound.dropped == {"future": 1}


def test_realtime_states_are_judged_by_the_mission_clock() -> None:
    run = RunState(load_scenario("thesis-4.4"), "realtime", SupervisorOptions())
    assert run.latest_allowed_t() == run.mission_time() == 0.0  # before the run
