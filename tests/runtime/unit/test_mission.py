"""The mission plan: ticks, perturbations, completion rules, the roster, a retune."""

from __future__ import annotations

import pytest

from swarm.exceptions import ConditionError, ScenarioError
from swarm.runtime.protocol.messages import AgentState, Perturb, Tick
from swarm.runtime.supervisor.mission import (
    PERTURB_LEAD_S,
    Mission,
    PlannedPerturbation,
    Roster,
    RunningFormation,
    retuned,
    tick_complete,
)
from swarm.scenario import Perturbation, Scenario, load_scenario

DT = 0.002


def scenario(**changes: object) -> Scenario:
    p = [
        Perturbation(t_s=0.3, agent=2, dx_m=0.1, dy_m=0.0),
        Perturbation(t_s=2.5 * DT, agent=1, dx_m=0.5, dy_m=-0.25),
        Perturbation(t_s=0.0, agent=3, dx_m=0.0, dy_m=0.2),
    ]
    base: dict[str, object] = {"duration_s": 1.0, "dt_s": DT, "perturbations": p}
    return load_scenario("thesis-4.3.1").replace(**{**base, **changes})


def test_steps_and_lockstep_ticks() -> None:
    m = Mission(scenario(duration_s=10 * DT), DT)
    assert m.steps == 10 and m.samples == 11
    assert list(m.lockstep_ticks) == list(range(12))  # tick 11 only collects tick 10's inputs
    assert Mission(scenario(duration_s=0.3), 0.1).steps == 3  # 0.3 / 0.1 rounds to 3, not 2


def test_tick_messages_carry_the_perturbations_due() -> None:
    s = scenario()
    m = Mission(s, DT)
    assert m.tick(0, 1) == Tick(k=0, t=0.0, perturbations=[(3, 0.0, 0.2)], ref_revision=1)
    assert m.tick(3, 2) == Tick(k=3, t=3 * DT, perturbations=[(1, 0.5, -0.25)], ref_revision=2)
    assert m.tick(150, 1).perturbations == [(2, 0.1, 0.0)]
    assert [k for k in m.lockstep_ticks if m.tick(k, 1).perturbations] == [0, 3, 150]
    assert m.due == s.displacements()  # the scenario's own schedule when the period is its dt


def test_perturbations_on_another_period() -> None:
    m = Mission(scenario(), 0.004)  # 2.5 dt = 0.005 s falls on tick 2 (t = 0.008)
    assert m.due == {0: [(3, 0.0, 0.2)], 2: [(1, 0.5, -0.25)], 75: [(2, 0.1, 0.0)]}


def test_metrics_every_and_progress() -> None:
    m = Mission(scenario(), DT)
    assert m.metrics_every(5.0) == 100
    assert Mission(scenario(), 0.5).metrics_every(5.0) == 1
    assert m.progress(0) == 0.0 and m.progress(250) == 0.5 and m.progress(501) == 1.0


def test_tick_complete() -> None:
    assert tick_complete({1, 2}, {1, 2, 3})
    assert not tick_complete({1, 2, 3}, {1, 2})
    assert tick_complete(set(), set())


def test_realtime_completion_rule() -> None:
    m = Mission(scenario(), 0.02)
    assert m.completed_up_to([], 5.0) is None  # nobody live
    assert m.completed_up_to([-1, 3], 0.5) is None  # agent 1 has no input yet, under a second in
    assert m.completed_up_to([7, 3, 9], 0.5) == 3  # every live agent has reported tick 3
    assert m.completed_up_to([-1, 3], 1.5) == 25  # a second ago: (1.5 - 1) / 0.02
    assert m.completed_up_to([40, 60], 1.5) == 40


def test_realtime_end() -> None:
    m = Mission(scenario(), 0.02)
    assert not m.over(1.03) and m.over(1.04 + 1e-12)


def test_perturbation_plan() -> None:
    plan = Mission(scenario(), 0.02).perturbation_plan()
    assert plan == [
        PlannedPerturbation(0.0, Perturb(agent=3, dx=0.0, dy=0.2, t_apply=0.0)),
        PlannedPerturbation(0.0, Perturb(agent=1, dx=0.5, dy=-0.25, t_apply=2.5 * DT)),
        PlannedPerturbation(0.0, Perturb(agent=2, dx=0.1, dy=0.0, t_apply=0.3)),
    ]
    late = Mission(scenario(perturbations=[Perturbation(t_s=0.8, agent=1, dx_m=1, dy_m=0)]), 0.02)
    assert [p.send_at for p in late.perturbation_plan()] == [pytest.approx(0.8 - PERTURB_LEAD_S)]


def test_roster() -> None:
    r = Roster(3)
    assert r.missing == [1, 2, 3]
    assert r.join(1) and not r.join(1)
    r.report(1, -1)
    r.join(2)
    r.report(3, -1)  # a hello before its token
    assert r.missing == [2, 3]
    r.report(2, -1)
    r.join(3)
    assert r.missing == []
    r.start()
    r.report(1, 0)
    r.report(2, 0)
    assert not r.tick_complete(0)
    assert r.leave(3) and not r.leave(3)
    assert r.tick_complete(0) and r.missing == [3]  # leaving also un-readies
    r.forget(0)
    assert not r.tick_complete(0)


def test_retuned_keeps_name_and_duration_of_the_run() -> None:
    s = scenario()
    moved = s.replace(name="moved", formation="other", duration_s=5.0)
    new = retuned(s, moved.model_dump_json(), DT)
    assert new.name == "moved" and new.formation == s.formation and new.duration_s == s.duration_s


def test_retuned_refuses() -> None:
    s = scenario()
    with pytest.raises(ScenarioError, match="invalid scenario"):
        retuned(s, b"{", DT)
    with pytest.raises(ValueError, match="3 robots, the new reference 4"):
        retuned(s, load_scenario("thesis-4.4").model_dump_json(), DT)
    bad = s.model_dump()
    bad["gains"]["c_theta"] = -1.0
    with pytest.raises(ConditionError, match="positive-gains"):
        retuned(s, Scenario.model_validate(bad).model_dump_json(), DT)


def test_ticks_carry_the_run_id() -> None:
    assert Mission(scenario(duration_s=10 * DT), DT).tick(1, 2, "abc").run == "abc"


def test_adopted_plan_leaves_out_the_perturbations_already_due() -> None:
    plan = Mission(scenario(), 0.02).perturbation_plan(after_t=0.1)
    assert [p.request.agent for p in plan] == [2]  # t = 0.3 only; 0.0 and 0.005 were before the adoption


def test_roster_drops_silent_agents_from_the_barrier_until_heard() -> None:
    r = Roster(3)
    for a in (1, 2, 3):
        r.join(a)
        r.report(a, -1)
    r.start()
    r.report(1, 0)
    r.report(2, 0)
    assert not r.tick_complete(0) and r.stuck(0) == [3]
    r.drop_silent(r.stuck(0))
    assert r.tick_complete(0) and r.silent == {3} and r.waiting == {1, 2}
    assert r.heard(3) and not r.heard(3)  # back: waited for again
    assert r.waiting == {1, 2, 3} and not r.silent
    assert not r.heard(4)  # not live: never waited for


def test_roster_rejoined_agent_enters_the_barrier_with_its_first_report() -> None:
    r = Roster(2)
    r.join(1)
    r.join(2)
    r.start()
    r.leave(2)
    assert r.waiting == {1}
    r.join(2)
    assert r.waiting == {1}  # live again, but not waited for before it reports
    r.heard(2)
    assert r.waiting == {1, 2}


def test_roster_keeps_no_reports_of_forgotten_ticks() -> None:
    r = Roster(1)
    r.report(1, 5)
    r.forget(5)
    r.report(1, 3)  # a late state of an old tick
    assert r.reported == {}


def _running(agent: int, seq: int, t: float, revision: int = 1) -> AgentState:
    return AgentState(
        agent=agent, seq=seq, tick=int(t / 0.02), t=t, x=0, y=0, theta=0, e_x=0, e_y=0, theta_e=0,
        ref_revision=revision,
    )  # fmt: skip


def test_running_formation_needs_a_flow_of_states_from_a_live_agent() -> None:
    w = RunningFormation(min_states=3)
    w.see(_running(1, 1, 5.0), b"", 100.0)
    w.see(_running(1, 2, 5.0), b"", 100.0)  # same t: not a flow
    assert w.running({1}) == []
    w.see(_running(1, 3, 5.02), b"", 100.02)
    w.see(_running(1, 4, 5.04, revision=3), b"", 100.04)
    assert w.running({1}) == [1] and w.running({2}) == [] and w.revision == 3
    assert w.mission_offset([1]) == pytest.approx(5.04 - 100.04)


def test_running_formation_offset_is_a_median() -> None:
    w = RunningFormation(min_states=1)
    for agent, offset in ((1, 1.0), (2, 1.1), (3, 1e9)):  # agent 3: a forged clock
        w.see(_running(agent, 1, 10.0 + offset), b"", 10.0)
    assert w.mission_offset([1, 2, 3]) == pytest.approx(1.1)
    assert w.mission_offset([]) == 0.0
