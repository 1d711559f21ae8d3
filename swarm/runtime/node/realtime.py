"""A realtime tick of a node's B robots, at t_k on the mission clock (drivers.py: RealtimeDriver).

    displacements due -> own error at t_k (observe) -> neighbour states in (the inlet takes what
    arrived since the last tick) -> neighbour choice on the freshest states heard (peers.py:
    realtime_choice, mutual range candidates) -> law -> plant over one period -> state out
Every datum is of the age it has: a neighbour is used while its latest state is at most max_age_s
old; car-likes steer on the e_j' of their neighbours' latest states (one exchange per tick).
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np

from swarm.core.exchange import Sensed
from swarm.runtime.node.fleet import Fleet
from swarm.runtime.node.health import Health
from swarm.runtime.node.inlet import Inlet
from swarm.runtime.node.outlet import Outlet
from swarm.runtime.node.peers import Heard, Pairs, PeerTable, realtime_choice, slots
from swarm.runtime.node.wiring import Wiring


class RealtimeTick:
    def __init__(
        self,
        fleet: Fleet,
        peers: PeerTable,
        wiring: Wiring,
        inlet: Inlet,
        outlet: Outlet,
        health: Health,
        max_age_s: float,
    ) -> None:
        self.fleet, self.peers, self.wiring, self.inlet, self.outlet = fleet, peers, wiring, inlet, outlet
        self.health, self.max_age_s = health, max_age_s
        self._was_of: tuple[list[Collection[int]], np.ndarray] | None = None

    def _was(self) -> np.ndarray:
        """The previous candidates as (B, N + 1) booleans by id (kept from the last realtime tick)."""
        candidates = self.fleet.last.candidates
        c = self._was_of
        if c is not None and c[0] is candidates:
            return c[1]
        was = np.zeros((len(self.fleet.ids), self.fleet.view.size + 1), dtype=bool)
        for b, ids in enumerate(candidates):
            was[b, list(ids)] = True
        return was

    def tick(self, k: int, t: float, halted: bool = False) -> None:
        """One realtime tick; `halted`: the robots stand still (v = omega = 0) but keep publishing."""
        fleet, view, last = self.fleet, self.fleet.view, self.fleet.last
        fleet.k = k
        fleet.perturb(t, k, [])
        obs = fleet.observe(t, *fleet.desired_at(k))
        self.wiring.drain_into(self.inlet.take)
        fresh = self.peers.fresh(t, self.max_age_s)
        heard = Heard.of(fresh, view.size, fleet.rates)
        rg = view.range
        b = len(fleet.ids)
        cand, chosen = realtime_choice(
            fleet.own,
            obs.q[:, :2],
            heard,
            self._was(),
            fleet.may,
            rg.radius_m if rg else None,
            rg.hysteresis_m if rg else 0.0,
        )
        last.candidates = [row for row in cand.per_robot(heard.ids[cand.k], b)]  # by increasing id
        was = np.zeros((b, view.size + 1), dtype=bool)
        was[cand.b, heard.ids[cand.k]] = True
        self._was_of = (last.candidates, was)
        if halted:
            chosen = Pairs.empty()
        ages = t - heard.t[chosen.k]
        last.nbr_age_max = np.zeros(b)
        np.maximum.at(last.nbr_age_max, chosen.b, ages)
        self.health.nbr_ages.extend(ages.tolist())
        nbrs, nbr_ids = slots(chosen, b, heard)  # with the latest e_j' heard, if the law steers on them
        sensed = None
        if view.safety is not None:
            at = {int(j): n for n, j in enumerate(heard.ids)}
            own = np.array([at.get(i, -1) for i in fleet.ids], dtype=np.int64)
            sensed = Sensed.nearby(obs.q, heard.xy, view.safety.sensing_radius_m, own, t - heard.t)
        if fleet.two_exchanges:
            last.e_rate = fleet.core.act_speed(obs, nbrs).e_rate
        fleet.act(k, obs, nbrs, nbr_ids, view.period_s, halted, sensed)
        self.outlet.publish(k, t, obs)  # the state at t_k with u_k (the plants moved on in act)
        self.outlet.flush_log(due_only=True)
