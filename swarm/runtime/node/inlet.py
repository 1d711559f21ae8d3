"""Neighbour states in: what a node's robots hear, through the admission path into the peer table.

    (key, payload, arrival) -> decode, sender (protocol/admission.py: StateAdmission)
    -> window (not from the future; lockstep: on the grid) -> sequence and ranges (PeerTable.accept)
    -> PeerTable, health counters (received, latency), the lockstep barrier (whose state came)
Every refusal is counted by reason (Inbound); a cell crossing's repeat is no refusal.
"""

from __future__ import annotations

from swarm.runtime.clock import MissionClock
from swarm.runtime.node.barrier import Barrier
from swarm.runtime.node.fleet import Fleet
from swarm.runtime.node.health import Health
from swarm.runtime.node.peers import PeerTable
from swarm.runtime.node.wiring import Received
from swarm.runtime.protocol.admission import AHEAD_TICKS, FUTURE_S, Inbound, StateAdmission, window_problem
from swarm.runtime.protocol.keys import Keys


class Inlet:
    def __init__(
        self,
        keys: Keys,
        fleet: Fleet,
        peers: PeerTable,
        inbound: Inbound,
        mission: MissionClock,
        health: Health,
        barrier: Barrier,
    ) -> None:
        self.fleet, self.peers, self.inbound = fleet, peers, inbound
        self.mission, self.health, self.barrier = mission, health, barrier
        # The ranges come after the sequence (PeerTable.accept): a known sender's absurd seq is a seq_jump.
        self.admission = StateAdmission(keys, fleet.view.size, inbound, ranges=False)

    def take(self, items: Received) -> None:
        """File received states (key, payload, arrival time or None). One pass over a burst: what is
        the same for every state is looked up once."""
        agent_of, decode_from, drop = self.admission.keys.agent_of, self.admission.decode_from, self.inbound.drop
        accept, own, health, mission, barrier = (
            self.peers.accept,
            self.fleet.index,
            self.health,
            self.mission,
            self.barrier,
        )
        view = self.fleet.view
        now_t = mission.now() if mission.ready else None
        if view.mode == "lockstep":  # ticks ahead of ours, and off the grid
            now, last_tick, grid = None, self.fleet.k + AHEAD_TICKS, view.period_s
        else:
            now, last_tick, grid = now_t, None, None
        for key, payload, received_at in items:
            msg = decode_from(agent_of(key), payload)
            if msg is None:
                continue
            reason = window_problem(msg, now, FUTURE_S, last_tick, grid_s=grid) or accept(msg)
            if reason is not None:
                if reason != "repeat":
                    drop(reason)
                continue
            if msg.agent not in own:  # a robot of this node is heard through the bus like any other
                health.rx_count += 1
                if msg.sent_at > 0 and now_t is not None:
                    arrived = now_t if received_at is None else mission.at(received_at)
                    health.rx_latency.append(arrived - msg.sent_at)
            if barrier.waiting is not None:
                barrier.arrived(msg)
