"""Displacements of a node's robots: scheduled ones from the Tick, on-demand ones from queries.

An on-demand request is checked at once (swarm/runtime/protocol/trust.py: perturbation_problem), held until
its t_apply, applied at the robot's first tick with t >= t_apply, and acknowledged with the new
position; a refused one is answered at once with the reason.
"""

from __future__ import annotations

import logging
from typing import Any

from swarm.core.plant import Plant
from swarm.runtime.protocol.admission import Inbound
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import Perturb, PerturbAck, encode
from swarm.runtime.protocol.trust import perturbation_problem

log = logging.getLogger("swarm.agent")
#: On-demand perturbations a robot holds until their t_apply.
PENDING_PER_ROBOT = 16


class Perturbations:
    def __init__(self, keys: Keys, inbound: Inbound, max_m: float) -> None:
        self.keys, self.inbound, self.max_m = keys, inbound, max_m
        self.pending: list[tuple[int, Perturb, Any]] = []  # (robot id, request, query)

    def request(self, agent: int, query: Any, now_t: float, end_t: float) -> None:
        msg = self.inbound.decode(Perturb, query.payload)
        error = "bad perturbation request" if msg is None or msg.agent != agent else None
        if msg is not None and error is None:
            error = perturbation_problem(msg, now_t, end_t, self.max_m)
            if error is None and sum(a == agent for a, _, _ in self.pending) >= PENDING_PER_ROBOT:
                error = f"{PENDING_PER_ROBOT} perturbations already pending"
        if error is not None:
            self.inbound.drop("bad_perturbation")
            query.reply(self.keys.agent_perturb(agent), encode(PerturbAck(agent=agent, applied=False, error=error)))
            return
        assert msg is not None
        self.pending.append((agent, msg, query))

    def apply_due(
        self, t: float, k: int, scheduled: list[tuple[int, float, float]], plants: Plant, index: dict[int, int]
    ) -> None:
        """At tick k (time t): the scheduled displacements of these robots, then the requests now due."""
        for agent, dx, dy in scheduled:
            if agent in index:
                plants.displace(index[agent], dx, dy)
                log.info("agent %d: displaced by (%g, %g) at t = %g (scheduled)", agent, dx, dy, t)
        keep = []
        for agent, msg, query in self.pending:
            if msg.t_apply is not None and t < msg.t_apply - 1e-9:
                keep.append((agent, msg, query))
                continue
            b = index[agent]
            plants.displace(b, msg.dx, msg.dy)
            q = plants.pose[b]
            log.info("agent %d: displaced by (%g, %g) at t = %g", agent, msg.dx, msg.dy, t)
            ack = PerturbAck(agent=agent, applied=True, t=t, tick=k, x=float(q[0]), y=float(q[1]))
            query.reply(self.keys.agent_perturb(agent), encode(ack))
        self.pending = keep
