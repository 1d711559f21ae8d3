"""The peer table and neighbour choice: silent peers age out, one-sided edges never couple."""

from __future__ import annotations

import numpy as np
import pytest

from swarm.runtime.bus import MemoryNetwork
from swarm.runtime.clock import MissionClock, VirtualClock
from swarm.runtime.node.agent import AgentOptions
from swarm.runtime.node.peers import FORGET_AFTER, PeerTable, mutual_candidates
from swarm.runtime.node.robots import Robots
from swarm.runtime.protocol.admission import Inbound
from swarm.runtime.protocol.formation import FormationView
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import AgentState, encode
from swarm.scenario.demo import switching_demo

MAX_AGE = 0.25


def state(agent: int, seq: int, t: float, xy: tuple[float, float], candidates: list[int]) -> AgentState:
    return AgentState(
        agent=agent,
        seq=seq,
        tick=int(round(t / 0.02)),
        t=t,
        x=xy[0],
        y=xy[1],
        theta=0.0,
        e_x=0.01,
        e_y=0.0,
        theta_e=0.0,
        candidates=candidates,
    )


def test_fresh_keeps_states_within_the_data_age_limit_and_forgets_long_silent_peers() -> None:
    table = PeerTable()
    table.joined(2)
    assert table.accept(state(2, 1, 1.0, (0, 0), [])) is None
    assert set(table.fresh(1.0 + MAX_AGE, MAX_AGE)) == {2}
    assert table.fresh(1.0 + MAX_AGE + 1e-6, MAX_AGE) == {}
    assert 2 in table.peers  # silent, not yet forgotten
    table.fresh(1.0 + FORGET_AFTER * MAX_AGE + 1e-6, MAX_AGE)
    assert 2 not in table.peers


def test_replays_are_stale_and_repeats_harmless() -> None:
    table = PeerTable()
    assert table.accept(state(3, 5, 0.1, (0, 0), [])) is None
    assert table.accept(state(3, 5, 0.1, (0, 0), [])) == "repeat"
    assert table.accept(state(3, 4, 0.08, (0, 0), [])) == "stale"


def test_mutual_candidates_need_both_ends() -> None:
    fresh = {2: state(2, 1, 0.0, (0, 0), [1]), 3: state(3, 1, 0.0, (0, 0), [4])}
    assert mutual_candidates(1, {2, 3}, fresh) == {2}


def robots_on_fake_clock(ids: list[int]) -> tuple[Robots, VirtualClock]:
    s = switching_demo(n=6)
    clock = VirtualClock(10.0)
    mission = MissionClock(clock.now)
    mission.set_origin(0.0)
    view = FormationView(s, 1, 0.02, "realtime")
    keys = Keys(s.formation)
    robots = Robots(
        MemoryNetwork().session(), keys, ids, view, AgentOptions(max_age_s=MAX_AGE), mission, Inbound(), PeerTable()
    )
    robots.declare(lambda fn, *a: fn(*a), lambda *a: None, clock.now)
    return robots, clock


def test_a_silent_peer_is_dropped_after_the_data_age_limit_and_a_one_sided_one_never_coupled() -> None:
    robots, clock = robots_on_fake_clock([1])
    keys = robots.keys
    me = robots.fleet.plants.pose[0, :2]
    near = (float(me[0]) + 0.05, float(me[1]))
    for j in (2, 3):
        robots.peers.joined(j)
    # Robot 2 lists robot 1 back; robot 3 is just as near but does not list robot 1.
    robots.bus.put(keys.state(2), encode(state(2, 1, 0.0, near, [1])))
    robots.bus.put(keys.state(3), encode(state(3, 1, 0.0, near, [2])))
    robots.realtime_tick(0, 0.0)
    assert set(robots.fleet.last.candidates[0]) == {2, 3}
    assert robots.fleet.last.neighbours == [[2]]
    # Robot 2 falls silent: still used while its last state is within the data-age limit ...
    k = int(MAX_AGE / 0.02)
    robots.realtime_tick(k, k * 0.02)
    assert robots.fleet.last.neighbours == [[2]]
    # ... and dropped on the first tick past it.
    robots.realtime_tick(k + 1, (k + 1) * 0.02)
    assert robots.fleet.last.neighbours == [[]]
    assert np.isfinite(robots.fleet.last.v).all()


@pytest.mark.parametrize("dense_pairs", [0, 10**9])  # the k-d tree narrowing, and every pair tested
def test_the_batched_realtime_choice_equals_the_per_robot_rule(
    dense_pairs: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """All B robots at once (pairs) choose exactly what each robot alone would (sets)."""
    from swarm.runtime.node import peers
    from swarm.runtime.node.peers import Heard, in_range, realtime_choice, slots

    monkeypatch.setattr(peers, "DENSE_PAIRS", dense_pairs)
    rng = np.random.default_rng(3)
    n, radius, hyst = 30, 0.8, 0.1
    for trial in range(40):
        xy = rng.uniform(0, 3, (n, 2))
        if trial % 4 == 0:  # pairs at exactly R and R + h: the rule's edges, not the tree's
            xy[1] = xy[0] + [radius, 0.0]
            xy[2] = xy[0] + [0.0, radius + hyst]
        fresh = {
            j: state(
                j,
                1,
                0.0,
                (float(xy[j - 1, 0]), float(xy[j - 1, 1])),
                sorted(rng.choice(np.arange(1, n + 1), 6, replace=False).tolist()),
            )
            for j in range(1, n + 1)
            if rng.random() < 0.8
        }
        own = np.array(sorted(rng.choice(np.arange(1, n + 1), 5, replace=False)), dtype=np.int64)
        if trial % 4 == 0:
            own = np.unique(np.concatenate([own, [1]]))
        prev = [set(rng.choice(np.arange(1, n + 1), 4, replace=False).tolist()) for _ in own]
        was = np.zeros((own.size, n + 1), dtype=bool)
        for b, c in enumerate(prev):
            was[b, list(c)] = True
        heard = Heard.of(fresh, n)
        cand, chosen = realtime_choice(own, xy[own - 1], heard, was, np.zeros_like(was), radius, hyst)
        nbrs, ids = slots(chosen, own.size, heard)
        cands = cand.per_robot(heard.ids[cand.k], own.size)
        for b, i in enumerate(own):
            others = {j: s for j, s in fresh.items() if j != i}
            want = in_range((float(xy[i - 1, 0]), float(xy[i - 1, 1])), others, prev[b], radius, hyst)
            assert set(cands[b]) == want and cands[b] == sorted(want)
            assert ids[b] == sorted(mutual_candidates(int(i), want, others))
            assert [int(j) + 1 for j in nbrs.index[b] if j >= 0] == ids[b]
            for slot, j in enumerate(ids[b]):  # each slot holds that neighbour's own numbers
                assert nbrs.e[b, slot].tolist() == [fresh[j].e_x, fresh[j].e_y]
                assert nbrs.theta_e[b, slot] == fresh[j].theta_e
            assert not nbrs.e[b, len(ids[b]) :].any()


def test_the_supervisors_roster_makes_peers_live_unless_their_token_was_seen_going() -> None:
    """Lockstep: a peer's token may reach a node after tick 0 started; the Tick's roster counts it
    live (so tick 0 waits for its state), but never brings back one whose token this node saw go."""
    from swarm.runtime.node.peers import PeerTable

    peers = PeerTable()
    peers.joined(2)
    peers.left(2)
    peers.live_by_roster([2, 3])
    assert peers.alive == {3}
    peers.joined(2)  # back with a new token
    peers.live_by_roster([2, 3])
    assert peers.alive == {2, 3}


def test_agents_and_the_supervisor_admit_states_through_the_same_checks() -> None:
    """One sequence rule and one range rule at both ends (swarm/runtime/protocol/admission.py); the
    agent's policy names the last seq again on the same tick a harmless repeat, the supervisor's a
    duplicate, and the agent checks the ranges after the sequence (a known sender's absurd seq is
    a seq_jump)."""
    from swarm.runtime.protocol.intake import StateIntake

    intake = StateIntake(Keys("f"), 3)
    table = PeerTable()
    for s, agent_says, supervisor_says in [
        (state(2, 5, 0.1, (0, 0), []), None, True),
        (state(2, 5, 0.1, (0, 0), []), "repeat", False),
        (state(2, 4, 0.08, (0, 0), []), "stale", False),
        (state(2, 2**64 - 1, 0.12, (0, 0), []), "seq_jump", False),
        (state(3, -1, 0.1, (0, 0), []), "seq_range", False),
    ]:
        assert table.accept(s) == agent_says
        decoded = intake.decode(intake.keys.state(s.agent), encode(s))
        assert (decoded is not None and intake.admit(decoded, 0.1)) == supervisor_says
    assert intake.dropped == {"duplicate": 1, "stale": 1, "seq_range": 2}
