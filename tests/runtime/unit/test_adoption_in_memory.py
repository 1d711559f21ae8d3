"""A supervisor that dies under a running realtime formation, with real agent nodes over the
in-memory bus: the agents carry on, a new supervisor adopts them and the run ends "completed" in
two segments; with no new supervisor, the agents halt their robots after their grace period, then
exit, and `recover` says the run was aborted because the supervisor died.

A supervisor "killed" here runs none of its exit path (no Control(stop), no "stopped" event, no
results, nothing buffered since its last flush reaches the disk) and its session closes, so its
liveliness token disappears: what kill -9 does to a supervisor process (tests/runtime/
test_supervisor_kill_9.py does that over Zenoh). Everything runs on one VirtualClock: the grace
periods and timeouts are the same on a loaded machine as on an idle one.
"""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import numpy as np

from swarm.results import read_trajectory_csv
from swarm.runtime.bus import MemoryBus, MemoryNetwork, Sample
from swarm.runtime.clock import VirtualClock
from swarm.runtime.node.agent import AgentNode, AgentOptions, run_agents
from swarm.runtime.protocol.cadence import LOG_REALTIME_S
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import AgentState, Decoder, Event
from swarm.runtime.recording.recovery import recover
from swarm.runtime.supervisor.supervisor import Supervisor, SupervisorOptions
from swarm.scenario import load_scenario
from swarm.sim import simulate

#: thesis-4.4 (4 robots, 50 Hz, saturated law) cut to 2.5 s, without its perturbation at 15 s.
SCENARIO = load_scenario("thesis-4.4").replace(duration_s=2.5, perturbations=[])
N = SCENARIO.size
KILL_AT_S = 1.0  # mission time at which the first supervisor dies
FLUSH_S = 0.1  # the supervisors' stream flush interval
SLACK_S = 0.2  # how late a flush may be on a loaded machine


class Listener:
    """Every agent state and event of the formation, with the local time each arrived."""

    def __init__(self, net: MemoryNetwork, keys: Keys, clock: VirtualClock) -> None:
        self.bus, self.clock = net.session(), clock
        self.states: list[tuple[float, AgentState]] = []
        self.events: list[Event] = []
        self._state, self._event = Decoder(AgentState), Decoder(Event)
        self.bus.subscribe(keys.all_states, self._on_state)
        self.bus.subscribe(keys.events, lambda s: self.events.append(self._event.decode(s.payload)))

    def _on_state(self, s: Sample) -> None:
        self.states.append((self.clock.now(), self._state.decode(s.payload)))

    def of(self, kind: str) -> list[Event]:
        return [e for e in self.events if e.kind == kind]

    def published(self) -> set[tuple[int, int]]:
        """(agent, tick) of every state of the run the agents published (realtime agents skip the
        ticks they are too late for, as on a loaded machine)."""
        return {(s.agent, s.tick) for _, s in self.states if 0 <= s.tick <= round(SCENARIO.duration_s / SCENARIO.dt_s)}

    def after(self, local: float) -> list[AgentState]:
        return [s for at, s in self.states if at > local and s.tick >= 0]


def kill(sup: Supervisor, bus: MemoryBus, task: asyncio.Future[Any]) -> None:
    """kill -9 of the supervisor: it puts and writes nothing more, its buffer is lost, its session
    (with its token) closes, its task ends without its exit path."""
    bus.put = lambda key, payload: None  # type: ignore[method-assign]
    sup.outlet.closed = True
    stream = sup.archive.stream
    if stream is not None and stream._fh is not None:
        fh, stream._fh = stream._fh, None  # what was flushed stays on disk; the buffer dies with it
        fh.close()
    sup._finish = lambda: {}  # type: ignore[method-assign]
    bus.close()
    task.cancel()


async def until(condition: Any, timeout_s: float, clock: VirtualClock) -> None:
    deadline = clock.now() + timeout_s
    while not condition():
        assert clock.now() < deadline, "condition not reached"
        await asyncio.sleep(0.01)


async def first_run(
    tmp_path: Path, options: AgentOptions, clock: VirtualClock
) -> tuple[MemoryNetwork, Listener, list[asyncio.Future[AgentNode]], float]:
    """A realtime run of SCENARIO over a fresh network whose supervisor dies at KILL_AT_S; returns
    the network, a listener, the agents' tasks and the local time of the kill."""
    net = MemoryNetwork()
    keys = Keys(SCENARIO.formation)
    listener = Listener(net, keys, clock)
    bus = net.session()
    sup_options = SupervisorOptions(join_timeout_s=10.0, flush_s=FLUSH_S, clock=clock)
    sup = Supervisor(SCENARIO, "realtime", bus, tmp_path, sup_options)
    task = asyncio.ensure_future(sup.run())
    agents: list[asyncio.Future[AgentNode]] = [
        asyncio.ensure_future(run_agents(net.session(), SCENARIO.formation, [i], options, clock=clock))
        for i in range(1, N + 1)
    ]
    await until(lambda: sup.t0 is not None and sup.mission_time() >= KILL_AT_S, 15.0, clock)
    kill(sup, bus, task)
    killed_at = clock.now()
    try:
        await task
    except asyncio.CancelledError:
        pass
    return net, listener, agents, killed_at


def recorded_ticks(out: Path) -> set[tuple[int, int]]:
    """(agent, tick) of every sample in out/trajectory.csv."""
    cols = read_trajectory_csv(out / "trajectory.csv")
    ticks = np.rint(cols["t"] / SCENARIO.dt_s).astype(int)
    return {(int(a), int(k)) for a, k in zip(cols["agent"], ticks, strict=True)}


def clean_final_errors() -> np.ndarray:
    """A clean run's final |e_i|: the discrete simulation (a clean realtime run tracks it to mm)."""
    run = simulate(SCENARIO)
    return np.hypot(run.e[-1, :, 0], run.e[-1, :, 1])


def test_a_new_supervisor_adopts_the_formation_of_one_that_died(tmp_path: Path) -> None:
    options = AgentOptions(reference_timeout_s=10.0)  # grace 5 s: the new supervisor comes well before
    clock = VirtualClock()

    async def main() -> tuple[dict[str, Any], Listener, list[AgentNode]]:
        net, listener, agents, killed_at = await first_run(tmp_path, options, clock)
        await asyncio.sleep(0.2)  # no supervisor for a while: the agents carry on
        carried = listener.after(killed_at)
        sup_options = SupervisorOptions(join_timeout_s=10.0, flush_s=FLUSH_S, clock=clock)
        sup2 = Supervisor(SCENARIO, "realtime", net.session(), tmp_path, sup_options)
        summary = await asyncio.wait_for(sup2.run(), 15.0)
        nodes = await asyncio.wait_for(asyncio.gather(*agents), 5.0)
        assert {s.agent for s in carried} == set(range(1, N + 1)) and all(s.v != 0.0 for s in carried), carried[-4:]
        return summary, listener, nodes

    summary, listener, nodes = clock.run(main())
    rt = summary["runtime"]
    assert rt["stopped"] == "completed", rt
    assert rt["segments"] == 2 and rt["lost"] == [] and rt["dropped_by_supervisor"] == {}
    assert KILL_AT_S + 0.2 <= rt["adopted_at_t"] < KILL_AT_S + 1.2, rt["adopted_at_t"]
    [adopted] = listener.of("supervisor-adopted")
    assert adopted.agents == list(range(1, N + 1)) and adopted.detail["absent"] == []
    lost = [e for e in listener.of("supervisor-lost") if e.t < rt["adopted_at_t"]]  # (not those as sup2 ends)
    assert sorted(a for e in lost for a in e.agents) == list(range(1, N + 1)) and not listener.of("robots-halted")
    assert all(not node.halted and node.run_id == adopted.detail["run"] for node in nodes)
    # The recording: segment 1 (replayed from the dead supervisor's stream), then segment 2; what
    # is missing is at most the agents' last log interval, the dead one's last flush interval and the time
    # before the adoption.
    assert (tmp_path / "stream" / "segment-1.msgpack").exists() and (tmp_path / "stream" / "segment-2.msgpack").exists()
    recorded = recorded_ticks(tmp_path)
    missing = sorted({k for _, k in listener.published() - recorded})
    lost_from, lost_to = KILL_AT_S - FLUSH_S - LOG_REALTIME_S - SLACK_S, rt["adopted_at_t"]
    assert all(lost_from <= k * SCENARIO.dt_s <= lost_to for k in missing), (missing, lost_from, lost_to)
    assert max(k for _, k in recorded) * SCENARIO.dt_s >= lost_to + 0.5  # and segment 2 goes on to the end
    [gap] = rt["unsupervised"]  # and the summary says which stretch nobody recorded
    assert lost_from <= gap["from_t"] <= KILL_AT_S + SCENARIO.dt_s and gap["to_t"] == rt["adopted_at_t"], gap
    # The formation never noticed: its final errors are a clean run's.
    final = np.asarray(summary["metrics"]["final_e_norm_m"])
    clean = clean_final_errors()
    assert np.all(np.abs(final - clean) < 0.005 + 0.1 * clean), (final, clean)
    assert recover(tmp_path)["runtime"]["stopped"] == "completed"  # the stream says the same


def test_without_a_supervisor_the_agents_halt_then_exit_and_recover_says_it_died(tmp_path: Path) -> None:
    options = AgentOptions(reference_timeout_s=10.0, supervisor_grace_s=0.5, orphan_timeout_s=1.0)
    clock = VirtualClock()

    async def main() -> tuple[Listener, list[AgentNode], float, float]:
        _, listener, agents, killed_at = await first_run(tmp_path, options, clock)
        nodes = await asyncio.wait_for(asyncio.gather(*agents), 5.0)  # they exit by themselves
        return listener, nodes, killed_at, clock.now()

    listener, nodes, killed_at, exited_at = clock.run(main())
    assert 1.4 <= exited_at - killed_at < 4.0, exited_at - killed_at  # grace 0.5 s + orphan timeout 1 s
    assert all(node.halted and node.stop.is_set() for node in nodes)
    halted = listener.of("robots-halted")
    assert sorted(a for e in halted for a in e.agents) == list(range(1, N + 1))
    for e in halted:
        assert 0.5 <= e.detail["after_s"] < 0.5 + SLACK_S
    # Before the grace ran out the robots drove on; after it they stand still, still publishing.
    before = [s for s in listener.after(killed_at) if s.t < min(e.t for e in halted) - SCENARIO.dt_s]
    assert before and all(s.v != 0.0 for s in before)
    halt_t = max(e.t for e in halted)
    still = [s for s in listener.after(killed_at) if s.t > halt_t]
    for i in range(1, N + 1):
        mine = [s for s in still if s.agent == i]
        assert mine and mine[-1].t - mine[0].t >= 1.0 - 2 * SLACK_S, i  # for the orphan timeout (1 s), halted
        assert all(s.v == 0.0 and s.omega == 0.0 for s in mine), i
        assert len({(s.x, s.y, s.theta) for s in mine}) == 1, i  # and the robot does not move
    # Nobody wrote results; the stream on disk has the run up to the kill.
    assert not (tmp_path / "summary.json").exists()
    summary = recover(tmp_path)
    rt = summary["runtime"]
    assert rt["stopped"] == "aborted" and rt["reason"] == "supervisor died" and rt["segments"] == 1
    recorded = recorded_ticks(tmp_path)
    assert {k for _, k in recorded} and max(k for _, k in recorded) * SCENARIO.dt_s <= KILL_AT_S + SCENARIO.dt_s
    flushed = {(a, k) for a, k in listener.published() if k * SCENARIO.dt_s <= KILL_AT_S - FLUSH_S - SLACK_S}
    assert flushed and flushed <= recorded, sorted(flushed - recorded)  # every state up to the last flush
