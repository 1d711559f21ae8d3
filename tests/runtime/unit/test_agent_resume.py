"""Halted robots resume when their own supervisor is back (token and run clock), not before."""

from __future__ import annotations

from swarm.runtime.bus import MemoryNetwork, Sample
from swarm.runtime.clock import VirtualClock
from swarm.runtime.node.agent import AgentNode, AgentOptions
from swarm.runtime.protocol.messages import Clock, Decoder, Event, encode


def node_halted_by_a_lost_supervisor() -> tuple[AgentNode, VirtualClock, list[Event]]:
    net = MemoryNetwork()
    clock = VirtualClock(100.0)
    node = AgentNode(net.session(), "resume", [1], AgentOptions(supervisor_grace_s=0.5), clock)
    events: list[Event] = []
    dec = Decoder(Event)
    net.session().subscribe(node.keys.events, lambda s: events.append(dec.decode(s.payload)))
    node.run_id = "run-a"
    assert node.mission.observe(10.0, clock.now())
    node._on_supervisor(Sample(node.keys.supervisor_alive, b"", "delete"))
    clock.advance(0.6)  # past the grace: the robots halt
    node._check_supervisor()
    assert node.halted
    return node, clock, events


def clock_of(run: str, t: float) -> bytes:
    return encode(Clock(seq=2, t=t, run=run))


def test_the_same_run_s_supervisor_back_resumes_the_robots() -> None:
    node, clock, events = node_halted_by_a_lost_supervisor()
    node._on_clock(clock_of("run-a", 10.7), clock.now())  # its clock, but its token is still gone
    assert node.halted
    node._on_supervisor(Sample(node.keys.supervisor_alive, b"", "put"))
    node._on_clock(clock_of("run-b", 10.75), clock.now())  # another run's clock: not ours
    assert node.halted
    clock.advance(0.1)
    node._on_clock(clock_of("run-a", 10.7), clock.now())
    assert not node.halted
    assert [e.kind for e in events] == ["supervisor-lost", "robots-halted", "refused", "robots-resumed"]
    assert events[2].detail["reason"] == "foreign_run"


def test_a_supervisor_that_stays_away_keeps_them_halted_then_they_exit() -> None:
    node, clock, _ = node_halted_by_a_lost_supervisor()
    clock.advance(node.options.orphan_timeout_s)
    node._check_supervisor()
    assert node.halted and node.stop.is_set()
