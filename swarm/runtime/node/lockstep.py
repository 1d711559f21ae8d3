"""A lockstep tick of a node's B robots, and the window of ticks one Tick grants.

    displacements due -> own error at t_k (observe) -> state out (tick k) -> barrier: the tick-k
    states of those each robot may couple with (reach.py) -> neighbour choice (range rule on the
    tick-k states, as the simulator) -> [two exchanges: e_i' out, barrier: the neighbours' e_j']
    -> law -> plant over one period
Both ends of an edge decide it from the same pair of tick-k positions with the simulator's
arithmetic, so a lockstep run equals the discrete simulation (swarm/core/step.py).
"""

from __future__ import annotations

import asyncio
import math
from dataclasses import dataclass

import numpy as np

from swarm.core.exchange import Sensed
from swarm.core.reference import DesiredStates
from swarm.core.step import Neighbours, Observation, in_range_of
from swarm.runtime.node.barrier import Barrier
from swarm.runtime.node.fleet import Fleet
from swarm.runtime.node.outlet import Outlet
from swarm.runtime.node.peers import PeerTable, padded
from swarm.runtime.node.reach import lockstep_required, required_in_cells
from swarm.runtime.protocol.messages import AgentState, Tick


@dataclass(frozen=True)
class Choice:
    """A lockstep tick between the neighbour choice and the act: who (with their tick-k states), the
    slots built from them, and what the safety filter senses."""

    chosen: list[list[tuple[int, AgentState]]]
    nbrs: Neighbours
    sensed: Sensed | None


class LockstepTick:
    def __init__(self, fleet: Fleet, peers: PeerTable, barrier: Barrier, outlet: Outlet) -> None:
        self.fleet, self.peers, self.barrier, self.outlet = fleet, peers, barrier, outlet
        self._required: list[set[int]] = []

    async def window(self, tick: Tick, stop: asyncio.Event) -> None:
        """The granted ticks tick.k .. tick.final, one after the other, each waiting for the tick-j
        states it couples with; the states go to the supervisor in logs (Outlet.flush_log)."""
        view = self.fleet.view
        self.peers.live_by_roster(j for j in tick.alive if 1 <= j <= view.size and j not in self.fleet.index)
        later: dict[int, list[tuple[int, float, float]]] = {}
        for j, agent, dx, dy in tick.later:
            later.setdefault(j, []).append((agent, dx, dy))
        # The reference over the window's grid in one call (as the simulator does over its whole grid).
        desired = self.fleet.desired_over(tick.k, tick.final)
        for j in range(tick.k, tick.final + 1):
            if stop.is_set():
                break
            step = tick if j == tick.k else Tick(k=j, t=j * view.period_s, perturbations=later.get(j, []), run=tick.run)
            if not await self.tick(step, desired, j - tick.k, stop):
                break
            self.outlet.flush_log(due_only=True)
        self.outlet.flush_log()

    async def tick(self, tick: Tick, desired: DesiredStates | None, sample: int, stop: asyncio.Event) -> bool:
        """One tick (`desired`: the desired states over a grid whose sample `sample` is tick.t);
        False if a stop came first."""
        obs = self._begin(tick, desired, sample)
        await self.barrier.wait(self.fleet.view.period_s)
        if stop.is_set():
            return False
        choice = self._choose(tick, obs)
        if self.fleet.two_exchanges:  # the neighbours' e_j' (swarm/core/step.py)
            await self.barrier.wait(self.fleet.view.period_s)
            if stop.is_set():
                return False
        self._act(tick, obs, choice)
        return True

    def _begin(self, tick: Tick, desired: DesiredStates | None, sample: int) -> Observation:
        """Displacements due, own errors, the tick-k states out; whose states are awaited."""
        fleet = self.fleet
        fleet.k = tick.k
        fleet.last.e_rate = None  # this tick's e_i' follows the neighbour choice (stage 1)
        fleet.perturb(tick.t, tick.k, [tuple(p) for p in tick.perturbations])  # type: ignore[misc]
        obs = fleet.observe(tick.t, desired, sample)
        self.outlet.publish(tick.k, tick.t, obs)
        jumps = {a: math.hypot(dx, dy) for a, dx, dy in tick.perturbations}
        self._required = self._required_at(tick.k, obs, jumps)
        need = set().union(*self._required) & self.peers.alive
        self.barrier.expect(tick.k, 0, {j for j in need if self.peers.at_tick(j, tick.k) is None})
        return obs

    def _required_at(self, k: int, obs: Observation, jumps: dict[int, float]) -> list[set[int]]:
        """Robots whose tick-k state each robot waits for (swarm/runtime/node/reach.py)."""
        view, ids = self.fleet.view, self.fleet.ids
        rg = view.range
        if rg is None or rg.cell_m is None:
            xy = obs.q[:, :2].tolist()
            return [lockstep_required(i, k, (x, y), jumps, view, self.peers) for i, (x, y) in zip(ids, xy, strict=True)]
        if k > 2:
            self.peers.forget_silent(k)  # only robots heard lately can matter
        return required_in_cells(ids, k, obs.q[:, :2], jumps, view, self.peers)

    def _choose(self, tick: Tick, obs: Observation) -> Choice:
        """Each robot's neighbours from the tick-k states (and, with the safety filter, the robots it
        senses). A two-exchange formation then publishes its e_i' and expects the neighbours'."""
        fleet, view, peers = self.fleet, self.fleet.view, self.peers
        gots = []
        for b in range(len(fleet.ids)):
            got = {j: s for j in self._required[b] & peers.alive if (s := peers.at_tick(j, tick.k))}
            if view.safety is not None:  # it waited for every robot it may sense, coupled or not
                got = {j: s for j, s in got.items() if view.may_couple(fleet.ids[b], j)}
            gots.append(got)
        if view.range is not None:
            self._candidates_in_range(obs.q[:, :2], gots)
            chosen = [[(j, got[j]) for j in sorted(c)] for got, c in zip(gots, fleet.last.candidates, strict=True)]
        else:
            chosen = [[(j, got[j]) for j in sorted(got)] for got in gots]
        rows = [[(j - 1, s.e_x, s.e_y, s.theta_e) for j, s in row] for row in chosen]
        theta = [[s.theta for _, s in row] for row in chosen]  # the Chapter 3 laws rotate e_j by theta_j
        rates = [[padded(s.error_rate, 3) for _, s in row] for row in chosen] if fleet.rates else None
        nbrs = Neighbours.from_lists(rows, theta=theta, error_rate=rates)
        sensed = self._sensed_at_tick(tick.k, obs) if view.safety is not None else None
        if fleet.two_exchanges:
            fleet.last.e_rate = fleet.core.act_speed(obs, nbrs).e_rate
            self.outlet.publish(tick.k, tick.t, obs, stage=1)
            need = {j for row in chosen for j, _ in row} & peers.alive
            self.barrier.expect(tick.k, 1, {j for j in need if peers.at_stage(j, tick.k, 1) is None})
        return Choice(chosen, nbrs, sensed)

    def _candidates_in_range(self, xy: np.ndarray, gots: list[dict[int, AgentState]]) -> None:
        """Each robot's candidates: the range rule with hysteresis (swarm.core.step.in_range_of) on
        the tick-k states it has, all robots in one call (per pair the same arithmetic as one by one)."""
        rg = self.fleet.view.range
        assert rg is not None
        candidates = self.fleet.last.candidates
        width = max((len(g) for g in gots), default=0)
        if width == 0:
            for b in range(len(gots)):
                candidates[b] = set()
            return
        ids = [sorted(g) for g in gots]
        flat: list[float] = []
        was: list[bool] = []
        for b, (got, row) in enumerate(zip(gots, ids, strict=True)):
            prev = candidates[b]
            for j in row:
                s = got[j]
                flat += (s.x, s.y)
                was.append(j in prev)
            pad = width - len(row)
            flat += [0.0, 0.0] * pad
            was += [False] * pad
        peer_xy = np.array(flat, dtype=float).reshape(len(gots), width, 2)
        keep = in_range_of(xy, peer_xy, np.array(was).reshape(len(gots), width), rg.radius_m, rg.hysteresis_m)
        for b, (row, keep_b) in enumerate(zip(ids, keep.tolist(), strict=True)):
            candidates[b] = {j for j, kept in zip(row, keep_b, strict=False) if kept}  # the padding cut off

    def _act(self, tick: Tick, obs: Observation, choice: Choice) -> None:
        """Act over one period on the chosen neighbours (with their e_j' if the formation exchanges twice)."""
        nbrs = choice.nbrs
        if self.fleet.two_exchanges:
            rates = []
            for row in choice.chosen:  # a neighbour silent since its first exchange couples with e_j' = 0
                got = [self.peers.at_stage(j, tick.k, 1) for j, _ in row]
                rates.append([padded(s.e_rate, 2) if s is not None else [0.0, 0.0] for s in got])
            nbrs = nbrs.with_e_rate(rates)
        ids = [[j for j, _ in row] for row in choice.chosen]
        self.fleet.act(tick.k, obs, nbrs, ids, self.fleet.view.period_s, sensed=choice.sensed)

    def _sensed_at_tick(self, k: int, obs: Observation) -> Sensed:
        """The tick-k positions of the robots this node waited for and of its own robots: what each
        robot's safety filter sees (those within the sensing radius, by increasing id)."""
        view, ids = self.fleet.view, self.fleet.ids
        assert view.safety is not None
        pos: dict[int, tuple[float, float]] = {}
        for j in set().union(*self._required) & self.peers.alive:
            if (s := self.peers.at_tick(j, k)) is not None:
                pos[j] = (s.x, s.y)
        for b, i in enumerate(ids):  # the very numbers it published for tick k
            pos[i] = (float(obs.q[b, 0]), float(obs.q[b, 1]))
        order = sorted(pos)
        xy = np.array([pos[j] for j in order], dtype=float)
        at = {j: n for n, j in enumerate(order)}
        own = np.array([at[i] for i in ids], dtype=np.int64)
        return Sensed.nearby(obs.q, xy, view.safety.sensing_radius_m, own)
