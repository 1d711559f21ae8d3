"""A node's B robots: their plants and core, what they hear, what they publish, one tick at a time.

The tick's data flow, for all B robots at once:
    take_state (PeerTable) -> core.observe -> neighbour choice (peers.py) -> core.act -> plant
    -> publish (one AgentState per robot, on its own key)
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from swarm.core.reference import DesiredStates
from swarm.core.step import Neighbours, Observation
from swarm.runtime.bus import Bus, Handle, Sample
from swarm.runtime.cells import Cell, CellListener, CellPublisher, cell_of
from swarm.runtime.clock import MissionClock
from swarm.runtime.formation import FormationView
from swarm.runtime.handoff import Handoff, Stamped
from swarm.runtime.health import Health
from swarm.runtime.inbound import Inbound
from swarm.runtime.keys import Keys
from swarm.runtime.messages import AgentState, StateLog, Tick, encode
from swarm.runtime.peers import Heard, PeerTable, in_range, realtime_choice, slots
from swarm.runtime.perturbations import Perturbations
from swarm.runtime.reach import lockstep_required
from swarm.runtime.states import robot_state
from swarm.runtime.trust import state_problem

log = logging.getLogger("swarm.agent")
#: Lockstep: a robot's states go to the supervisor in a StateLog every this many ticks, or sooner
#: (LOG_S of wall time since the last, the end of a granted window, the end of the run).
LOG_TICKS = 64
LOG_S = 0.02
#: Realtime: the states go to the supervisor in a StateLog this often (a few per log, not one
#: message per state: the supervisor of a thousand robots takes in hundreds of logs a second).
LOG_REALTIME_S = 0.25


class Robots:
    def __init__(
        self,
        bus: Bus,
        keys: Keys,
        ids: list[int],
        view: FormationView,
        options: Any,
        mission: MissionClock,
        inbound: Inbound,
        peers: PeerTable,
        resume: dict[int, tuple[float, float, float]] | None = None,
    ) -> None:
        self.bus, self.keys, self.ids, self.options = bus, keys, ids, options
        self.mission, self.inbound = mission, inbound
        self.index = {i: b for b, i in enumerate(ids)}
        resume = resume or {}
        if resume:
            log.info("agents %s: resuming robots %s where they were last recorded", ids, sorted(resume))
        start = [
            options.pose if options.pose is not None else resume.get(i, view.scenario.robots[i - 1].initial)
            for i in ids
        ]
        self.plants = view.scenario.plants([i - 1 for i in ids], start)
        self.peers = peers
        self.health = Health()
        self.misses: Callable[[], int] = lambda: 0
        b = len(ids)
        self.seq = 0
        self.last_v, self.last_w = np.zeros(b), np.zeros(b)
        self.last_tick = -1
        self.last_nbrs: list[list[int]] = [[] for _ in ids]
        self.candidates: list[set[int]] = [set() for _ in ids]
        self.nbr_age_max = np.zeros(b)
        self.perturbations = Perturbations(keys, inbound, options.max_perturbation_m)
        self.waiting: tuple[int, set[int]] | None = None  # lockstep: (tick, ids still missing)
        self.current_k = -1
        self.arrived: Callable[[], None] = lambda: None
        self._handles: list[Handle] = []
        self._inboxes: list[Any] = []
        self._stamped = Stamped(lambda: 0.0, 1)
        self._flat: dict[str, Handle] = {}
        self._subscribe: Callable[[str], Handle] | None = None
        self._cells: CellListener | None = None
        self._pubs: list[Any] = []
        self._log_pubs: list[Any] = []
        self._logs: list[list[bytes]] = [[] for _ in ids]
        self._logged_at = 0.0
        self._log_every_s = LOG_S
        self._now: Callable[[], float] = lambda: 0.0
        self.retune(view)

    def retune(self, view: FormationView) -> None:
        self.view = view
        self.core = view.scenario.core([i - 1 for i in self.ids])
        self._own = np.array(self.ids, dtype=np.int64)
        self._may = np.zeros((len(self.ids), view.size + 1), dtype=bool)  # by id: who each may couple with
        for b, i in enumerate(self.ids):
            self._may[b, list(view.potential(i))] = True
        if getattr(self, "_subscribe", None) is not None:
            self._follow_graph()

    # ---- declarations ----

    def declare(
        self,
        soon: Callable[..., None],
        on_state: Callable[..., None],
        on_perturb: Callable[..., None],
        now: Callable[[], float],
    ) -> None:
        """Subscriptions first (hear the others before they can see us), then queryables and tokens."""
        lockstep = self.view.mode == "lockstep"

        handoff: Handoff[Sample] = Handoff(soon, lambda s: on_state(s, None), self.options.state_inbox)
        stamped = Stamped(now, self.options.state_inbox)
        self._stamped = stamped

        def subscribe(key: str) -> Handle:
            if lockstep:  # each burst of states may complete the barrier: to the loop, one wake-up per burst
                return self.bus.subscribe(key, handoff.push)
            if len(self.ids) == 1:  # filed with arrival times (latency measured), taken in at the tick
                return self.bus.subscribe(key, lambda s: stamped.push(s.key, s.payload))
            box = self.bus.inbox(key, self.options.state_inbox)  # many robots: states wait inside Zenoh
            self._inboxes.append(box)
            return box

        self._subscribe = subscribe
        if self.view.cell_m is None:
            self._follow_graph()
            self._pubs = [self.bus.publisher(self.keys.state(i)) for i in self.ids]
        else:
            self._cells = CellListener(lambda c: subscribe(self.keys.cell_states(c)))
            self._cells.follow(self._own_cells(self.plants.pose))
            self._pubs = [self._cell_publisher(i) for i in self.ids]
        self._log_pubs = [self.bus.publisher(self.keys.log(i)) for i in self.ids]
        self._log_every_s = LOG_S if lockstep else LOG_REALTIME_S
        self._now = now
        for i in self.ids:
            self._handles.append(self.bus.queryable(self.keys.agent_perturb(i), _forward(soon, on_perturb, i)))
        for i in self.ids:
            self._handles.append(self.bus.token(self.keys.alive(i)))

    def _follow_graph(self) -> None:
        """Flat keys: a fixed graph's neighbours' state keys only (messages grow with the edges, not
        with N^2); a range graph's every state."""
        if self._subscribe is None or self.view.cell_m is not None:
            return
        if self.view.range is not None:
            want = {self.keys.all_states}
        else:
            peers = set().union(*(self.view.potential(i) for i in self.ids))
            want = {self.keys.state(j) for j in peers}
        for key in want - self._flat.keys():
            self._flat[key] = self._subscribe(key)
        for key in set(self._flat) - want:
            self._flat.pop(key).close()

    def _cell_publisher(self, i: int) -> CellPublisher:
        return CellPublisher(lambda c: self.bus.publisher(self.keys.cell_state(c, i)))

    def _own_cells(self, q: np.ndarray) -> list[Cell]:
        assert self.view.cell_m is not None
        return [cell_of((float(x), float(y)), self.view.cell_m) for x, y in q[:, :2]]

    def close(self) -> None:
        self.flush_log()
        for h in [*self._handles, *self._pubs, *self._log_pubs, *self._flat.values()]:
            h.close()
        if self._cells is not None:
            self._cells.close()

    # ---- inbound ----

    def peer_left(self, j: int) -> None:
        """A peer's token went: it is not waited for any more."""
        if self.waiting is not None and j in self.waiting[1]:
            self.waiting[1].discard(j)
            if not self.waiting[1]:
                self.arrived()

    def take_state(self, key: str, payload: bytes, received_at: float | None) -> None:
        sender = self.keys.agent_of(key)
        msg = self.inbound.decode(AgentState, payload)
        if msg is None:
            return
        if sender is None or msg.agent != sender or not 1 <= msg.agent <= self.view.size:
            self.inbound.drop("unknown_sender")
            return
        now_t = self.mission.now() if self.mission.ready else None
        problem = state_problem(msg, self.view.mode, now_t, self.current_k, self.view.period_s)
        if problem:
            self.inbound.drop(problem)
            return
        reason = self.peers.accept(msg)
        if reason is not None:
            if reason != "repeat":
                self.inbound.drop(reason)
            return
        if msg.agent in self.index:  # a robot of this node, heard through the bus like any other
            self._arrival(msg)
            return
        self.health.rx_count += 1
        if msg.sent_at > 0 and self.mission.ready:
            arrived = self.mission.now() if received_at is None else self.mission.at(received_at)
            self.health.rx_latency.append(arrived - msg.sent_at)
        self._arrival(msg)

    def _arrival(self, msg: AgentState) -> None:
        """Lockstep: cross the sender off the tick's missing set."""
        w = self.waiting
        if w is not None and msg.tick == w[0] and msg.agent in w[1]:
            w[1].discard(msg.agent)
            if not w[1]:
                self.arrived()

    def _drain(self) -> None:
        for key, payload, at in self._stamped.drain():
            self.take_state(key, payload, at)
        for box in self._inboxes:
            if not box.closed:
                for s in box.drain():
                    self.take_state(s.key, s.payload, None)

    def queue_perturbation(self, agent: int, query: Any) -> None:
        now_t = self.mission.now() if self.mission.ready else self.current_k * self.view.period_s
        self.perturbations.request(agent, query, now_t, self.view.scenario.duration_s)

    # ---- the tick ----

    def _perturb(self, t: float, k: int, scheduled: list[tuple[int, float, float]]) -> None:
        self.perturbations.apply_due(t, k, scheduled, self.plants, self.index)

    def _publish(self, k: int, t: float, obs: Observation) -> None:
        figures = self.health.figures(self.mission.local_now())
        sent_at = self.mission.now() if self.mission.ready else 0.0
        cells = self._own_cells(obs.q) if self.view.cell_m is not None else None
        if cells is not None and self._cells is not None:
            self._cells.follow(cells)
        dropped = dict(self.inbound.dropped)
        for b, i in enumerate(self.ids):
            self.seq += 1
            msg = robot_state(self, b, i, k, t, obs, figures, sent_at, dropped, cells[b] if cells is not None else None)
            payload = encode(msg)
            if self._log_pubs:
                self._logs[b].append(payload)
            pub = self._pubs[b]
            if cells is None:
                pub.put(payload)
            else:
                pub.put(payload, cells[b])

    def hello(self) -> None:
        """State at tick -1: ready for tick 0."""
        self._publish(-1, 0.0, self.core.observe(0.0, self.plants.pose))
        self.flush_log()

    def flush_log(self, due_only: bool = False) -> None:
        """Send each robot's states since its last log to the supervisor (due_only: only if LOG_TICKS
        states are waiting or LOG_S (lockstep) / LOG_REALTIME_S (realtime) has passed)."""
        if not self._log_pubs or not self._logs[0]:
            return
        now = self._now()
        if due_only and len(self._logs[0]) < LOG_TICKS and now - self._logged_at < self._log_every_s:
            return
        self._logged_at = now
        for b, i in enumerate(self.ids):
            self._log_pubs[b].put(encode(StateLog(agent=i, states=self._logs[b])))
            self._logs[b] = []

    def _act(
        self, k: int, obs: Observation, nbrs: Neighbours, nbr_ids: list[list[int]], dt: float, halted: bool = False
    ) -> None:
        cmd = self.core.act(obs, nbrs, dt)
        v, w = (np.zeros(len(self.ids)), np.zeros(len(self.ids))) if halted else (cmd.v, cmd.omega)
        self.plants.command(*self.view.limits.apply(v, w), dt)  # = cmd.plant_inputs() (unicycles)
        self.last_v, self.last_w, self.last_tick = v, w, k
        self.last_nbrs = nbr_ids
        deg = self.view.max_degree
        if deg is not None:
            over = sum(len(row) > deg for row in nbr_ids)
            if over and self.health.degree_exceeded == 0:
                log.warning(
                    "agents %s: more neighbours than the graph's max_degree %d: the sampled-stability "
                    "bound assumed at most that many",
                    self.ids,
                    deg,
                )
            self.health.degree_exceeded += over

    def hold(self, seconds: float) -> None:
        """The robots keep their last input (a realtime tick came whole periods late)."""
        v, w = self.view.limits.apply(self.last_v, self.last_w)
        self.plants.command(v, w, seconds)

    # lockstep

    def begin_lockstep(self, tick: Tick, desired: DesiredStates | None = None, sample: int = 0) -> Observation:
        """Perturbations due, own errors, publish the tick-k states; note whose states are awaited.
        `desired`: the desired states over a grid whose sample `sample` is tick.t (else evaluated at t)."""
        self.current_k = tick.k
        self._perturb(tick.t, tick.k, [tuple(p) for p in tick.perturbations])  # type: ignore[misc]
        obs = self.core.observe(tick.t, self.plants.pose, desired, sample)
        self._publish(tick.k, tick.t, obs)
        jumps = {a: math.hypot(dx, dy) for a, dx, dy in tick.perturbations}
        self._required = [self._required_for(b, tick.k, obs, jumps) for b in range(len(self.ids))]
        need = set().union(*self._required) & self.peers.alive
        self.waiting = (tick.k, {j for j in need if self.peers.at_tick(j, tick.k) is None})
        return obs

    def missing_at(self, tick: Tick) -> set[int]:
        return set() if self.waiting is None else self.waiting[1]

    def _required_for(self, b: int, k: int, obs: Observation, jumps: dict[int, float]) -> set[int]:
        """Robots whose tick-k state robot b waits for (swarm/runtime/reach.py)."""
        rg = self.view.range
        if rg is not None and rg.cell_m is not None and k > 2:
            self.peers.forget_silent(k)  # only robots heard lately can matter
        return lockstep_required(self.ids[b], k, (float(obs.q[b, 0]), float(obs.q[b, 1])), jumps, self.view, self.peers)

    def finish_lockstep(self, tick: Tick, obs: Observation) -> None:
        """Choose each robot's neighbours from the tick-k states, then act over one period."""
        self.waiting = None
        chosen = []
        for b in range(len(self.ids)):
            got = {j: s for j in self._required[b] & self.peers.alive if (s := self.peers.at_tick(j, tick.k))}
            if self.view.range is not None:
                rg = self.view.range
                xy = (float(obs.q[b, 0]), float(obs.q[b, 1]))
                self.candidates[b] = in_range(xy, got, self.candidates[b], rg.radius_m, rg.hysteresis_m)
                ids = sorted(self.candidates[b])
            else:
                ids = sorted(got)
            chosen.append([(j, got[j]) for j in ids])
        nbrs = Neighbours.from_lists(
            [[(j - 1, s.e_x, s.e_y, s.theta_e) for j, s in row] for row in chosen],
            theta=[[s.theta for _, s in row] for row in chosen],  # the Chapter 3 laws rotate e_j by theta_j
        )
        self._act(tick.k, obs, nbrs, [[j for j, _ in row] for row in chosen], self.view.period_s)

    # realtime

    def realtime_tick(self, k: int, t: float, halted: bool = False) -> None:
        """One realtime tick; `halted`: the robots stand still (v = omega = 0) but keep publishing."""
        self.current_k = k
        self._perturb(t, k, [])
        obs = self.core.observe(t, self.plants.pose)
        self._drain()
        fresh = self.peers.fresh(t, self.options.max_age_s)
        heard = Heard.of(fresh, self.view.size)
        rg = self.view.range
        was = np.zeros((len(self.ids), self.view.size + 1), dtype=bool)
        for b, c in enumerate(self.candidates):
            was[b, list(c)] = True
        cand, chosen = realtime_choice(
            self._own, obs.q[:, :2], heard, was, self._may, rg.radius_m if rg else None, rg.hysteresis_m if rg else 0.0
        )
        self.candidates = [set(heard.ids[row].tolist()) for row in cand]
        if halted:
            chosen = np.zeros_like(chosen)
        ages = np.where(chosen, t - heard.t[None, :], np.nan)
        self.nbr_age_max = np.nan_to_num(np.nanmax(ages, axis=1, initial=0.0))
        self.health.nbr_ages.extend(ages[chosen].tolist())
        nbrs, nbr_ids = slots(chosen, heard)
        self._act(k, obs, nbrs, nbr_ids, self.view.period_s, halted)
        self._publish(k, t, obs)
        self.flush_log(due_only=True)
        # The plant was commanded inside _act; the published state is the one at t_k with u_k.


def _forward(soon: Callable[..., None], handler: Callable[..., None], agent: int) -> Callable[[Any], None]:
    return lambda query: soon(handler, agent, query)
