"""A node's B robots: their plants and core, what they hear, what they publish, one tick at a time.

The tick's data flow, for all B robots at once:
    take_states (PeerTable) -> core.observe -> neighbour choice (peers.py) -> core.act -> plant
    -> publish (one AgentState per robot, on its own key; past the observers' budget every n-th
       also on its view key, for the dashboard: view_stride)

A formation with car-likes (core.exchanges == 2, swarm/core/step.py) exchanges twice per tick in
lockstep: after the neighbour choice each robot publishes its e_i' (core.act_speed) in a second
state of the same tick (stage 1) and waits for its neighbours' before it steers. In realtime the
steering uses the e_j' of the neighbours' latest states (like every other realtime datum, of the
age they have). The [safety] filter sees every robot heard within its sensing radius.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Collection, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm.core.exchange import Commands, Sensed
from swarm.core.geometry import FloatArray
from swarm.core.plants import halt_inputs
from swarm.core.reference import DesiredStates
from swarm.core.step import Neighbours, Observation, in_range_of
from swarm.runtime.bus import Bus, Handle, Sample
from swarm.runtime.bus.handoff import Handoff, Stamped
from swarm.runtime.clock import MissionClock
from swarm.runtime.node.cells import Cell, CellListener, CellPublisher
from swarm.runtime.node.health import Health
from swarm.runtime.node.peers import Heard, Pairs, PeerTable, padded, realtime_choice, slots
from swarm.runtime.node.perturbations import Perturbations
from swarm.runtime.node.reach import lockstep_required, required_in_cells
from swarm.runtime.node.states import tick_states
from swarm.runtime.protocol.cadence import (
    DESIRED_AHEAD,
    LOG_S,
    LOG_TICKS,
    lockstep_log_interval,
    realtime_log_interval,
    view_stride,
)
from swarm.runtime.protocol.formation import FormationView
from swarm.runtime.protocol.inbound import Inbound
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import AgentState, Dropped, StateLog, Tick, encode
from swarm.runtime.protocol.trust import state_problem

log = logging.getLogger("swarm.agent")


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
        self.last_u: tuple[FloatArray, FloatArray] = (np.zeros(b), np.zeros(b))  # what the plants took
        self.last_applied: list[list[float]] = [[] for _ in ids]  # AgentState.input_applied of each robot
        self.last_safety: tuple[np.ndarray, np.ndarray] | None = None  # (active, feasible) of the last input
        self.e_rate: FloatArray | None = None  # (B, 2) e_i' of the tick (formations with car-likes)
        self.halted = False
        self._desired: tuple[Any, int, DesiredStates] | None = None  # (core, first tick, desired states)
        self.last_tick = -1
        self.last_nbrs: list[list[int]] = [[] for _ in ids]
        self.candidates: list[Collection[int]] = [set() for _ in ids]  # each robot's range candidates
        self._was_of: tuple[list[Collection[int]], np.ndarray] | None = None
        self.nbr_age_max = np.zeros(b)
        self.perturbations = Perturbations(keys, inbound, options.max_perturbation_m)
        self.waiting: tuple[int, int, set[int]] | None = None  # lockstep: (tick, stage, ids still missing)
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
        self._view_pubs: list[Any] = []
        self._view_due: list[frozenset[int]] = []  # by tick mod stride: the robots (b) that put a view
        self._now: Callable[[], float] = lambda: 0.0
        self.retune(view)

    def retune(self, view: FormationView) -> None:
        self.view = view
        self.core = view.scenario.core([i - 1 for i in self.ids])
        self.two_exchanges = self.core.exchanges == 2
        self._rates = self.two_exchanges or self.core.state_width == 5  # e_j' or error rates on the wire
        self._plant_rows = getattr(self.core, "plants", None)
        self._own = np.array(self.ids, dtype=np.int64)
        self._may = np.zeros((len(self.ids), view.size + 1), dtype=bool)  # by id: who each may couple with
        for b, i in enumerate(self.ids):
            self._may[b, list(view.potential(i))] = True
        if getattr(self, "_subscribe", None) is not None:
            self._follow_graph()
            self._follow_view()

    # ---- declarations ----

    def declare(
        self,
        soon: Callable[..., None],
        on_perturb: Callable[..., None],
        now: Callable[[], float],
    ) -> None:
        """Subscriptions first (hear the others before they can see us), then queryables and tokens."""
        lockstep = self.view.mode == "lockstep"

        def take_burst(burst: list[Sample]) -> None:
            self.take_states((s.key, s.payload, None) for s in burst)

        handoff: Handoff[Sample] = Handoff(soon, capacity=self.options.state_inbox, consume_all=take_burst)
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
            self._pubs = [self.bus.publisher(self.keys.state(i), block=lockstep) for i in self.ids]
        else:
            self._cells = CellListener(lambda c: subscribe(self.keys.cell_states(c)))
            self._cells.follow(self._own_cells(self.plants.pose))
            self._pubs = [self._cell_publisher(i, lockstep) for i in self.ids]
        self._log_pubs = [self.bus.publisher(self.keys.log(i), block=lockstep) for i in self.ids]
        self._log_every_s = lockstep_log_interval(self.view.size) if lockstep else realtime_log_interval(self.view.size)
        self._now = now
        self._follow_view()
        for i in self.ids:
            self._handles.append(self.bus.queryable(self.keys.agent_perturb(i), _forward(soon, on_perturb, i)))
        for i in self.ids:
            self._handles.append(self.bus.token(self.keys.alive(i)))

    def _follow_graph(self) -> None:
        """Flat keys: a fixed graph's neighbours' state keys only (messages grow with the edges, not
        with N^2); a range graph's every state."""
        if self._subscribe is None or self.view.cell_m is not None:
            return
        if self.view.range is not None or self.view.safety is not None:  # the filter senses every robot
            want = {self.keys.all_states}
        else:
            peers = set().union(*(self.view.potential(i) for i in self.ids))
            want = {self.keys.state(j) for j in peers}
        for key in want - self._flat.keys():
            self._flat[key] = self._subscribe(key)
        for key in set(self._flat) - want:
            self._flat.pop(key).close()

    def _follow_view(self) -> None:
        """Past VIEW_BUDGET_HZ: robot i puts its tick-k state on its view key when (k + i) % n == 0
        (n = view_stride), so a host's view puts are spread over the ticks."""
        n = view_stride(self.view.size, self.view.period_s, self.view.mode)
        if n == 1:
            self._view_due = []
            return
        if not self._view_pubs:
            self._view_pubs = [self.bus.publisher(self.keys.view(i)) for i in self.ids]
        self._view_due = [frozenset(b for b, i in enumerate(self.ids) if (r + i) % n == 0) for r in range(n)]

    def _cell_publisher(self, i: int, block: bool) -> CellPublisher:
        return CellPublisher(lambda c: self.bus.publisher(self.keys.cell_state(c, i), block))

    def _own_cells(self, q: np.ndarray) -> list[Cell]:
        assert self.view.cell_m is not None  # cell_of's arithmetic, for all robots at once
        return [(cx, cy) for cx, cy in np.floor(q[:, :2] / self.view.cell_m).astype(np.int64).tolist()]

    def close(self) -> None:
        self.flush_log()
        for h in [*self._handles, *self._pubs, *self._log_pubs, *self._view_pubs, *self._flat.values()]:
            h.close()
        if self._cells is not None:
            self._cells.close()

    # ---- inbound ----

    def peer_left(self, j: int) -> None:
        """A peer's token went: it is not waited for any more."""
        if self.waiting is not None and j in self.waiting[2]:
            self.waiting[2].discard(j)
            if not self.waiting[2]:
                self.arrived()

    def take_states(self, items: Iterable[tuple[str, bytes, float | None]]) -> None:
        """File received states (key, payload, arrival time or None): decode, check (sender =
        key, swarm/runtime/protocol/trust.py), keep in the peer table; every refusal counted by reason.
        One pass over a burst: what is the same for every state is looked up once."""
        agent_of, decode, drop = self.keys.agent_of, self.inbound.decoder(AgentState).decode, self.inbound.drop
        accept, own, health, mission = self.peers.accept, self.index, self.health, self.mission
        size, mode, k, period = self.view.size, self.view.mode, self.current_k, self.view.period_s
        now_t = mission.now() if mission.ready else None
        for key, payload, received_at in items:
            sender = agent_of(key)
            try:
                msg = decode(payload)
            except Dropped as exc:
                drop(exc.reason)
                continue
            if sender is None or msg.agent != sender or not 1 <= sender <= size:
                drop("unknown_sender")
                continue
            problem = state_problem(msg, mode, now_t, k, period)
            if problem:
                drop(problem)
                continue
            reason = accept(msg)
            if reason is not None:
                if reason != "repeat":
                    drop(reason)
                continue
            if sender not in own:  # a robot of this node is heard through the bus like any other
                health.rx_count += 1
                if msg.sent_at > 0 and now_t is not None:
                    arrived = now_t if received_at is None else mission.at(received_at)
                    health.rx_latency.append(arrived - msg.sent_at)
            if self.waiting is not None:
                self._arrival(msg)

    def _arrival(self, msg: AgentState) -> None:
        """Lockstep: cross the sender off the tick's missing set."""
        w = self.waiting
        if w is not None and msg.tick == w[0] and msg.stage >= w[1] and msg.agent in w[2]:
            w[2].discard(msg.agent)
            if not w[2]:
                self.arrived()

    def _drain(self) -> None:
        self.take_states(self._stamped.drain())
        for box in self._inboxes:
            if not box.closed:
                self.take_states((s.key, s.payload, None) for s in box.drain())

    def queue_perturbation(self, agent: int, query: Any) -> None:
        now_t = self.mission.now() if self.mission.ready else self.current_k * self.view.period_s
        self.perturbations.request(agent, query, now_t, self.view.scenario.duration_s)

    # ---- the tick ----

    def _perturb(self, t: float, k: int, scheduled: list[tuple[int, float, float]]) -> None:
        self.perturbations.apply_due(t, k, scheduled, self.plants, self.index)

    def _publish(self, k: int, t: float, obs: Observation, stage: int = 0) -> None:
        """Each robot's tick-k state; stage 1: the second exchange's (with e_i'), not logged."""
        figures = self.health.figures(self.mission.local_now())
        sent_at = self.mission.now() if self.mission.ready else 0.0
        cells = self._own_cells(obs.q) if self.view.cell_m is not None else None
        if cells is not None and self._cells is not None and stage == 0:
            self._cells.follow(cells)
        pubs, logs, log = self._pubs, self._logs, bool(self._log_pubs) and stage == 0
        due = self._view_due
        view = due[k % len(due)] if due and stage == 0 and k >= 0 else frozenset()
        for b, msg in enumerate(tick_states(self, k, t, obs, figures, sent_at, cells, stage)):
            payload = encode(msg)
            if log:
                logs[b].append(payload)
            if b in view:
                self._view_pubs[b].put(payload)
            if cells is None:
                pubs[b].put(payload)
            else:
                pubs[b].put(payload, cells[b])
        self.seq += len(self.ids)

    def hello(self) -> None:
        """State at tick -1: ready for tick 0. Its log goes out with a blocking put, not on the
        realtime log publisher just declared (which drops rather than wait): the supervisor waits
        for every hello, and through those publishers a host's last robots' hellos, sent in one
        burst with the others, were lost in 2 of 10 launches of 500 robots in 2 hosts."""
        self._publish(-1, 0.0, self.core.observe(0.0, self.plants.state))
        self.flush_log(block=True)

    def flush_log(self, due_only: bool = False, block: bool = False) -> None:
        """Send each robot's states since its last log to the supervisor (due_only: only if LOG_TICKS
        states are waiting or LOG_S (lockstep) / realtime_log_interval (realtime) has passed;
        block: wait for room in the send queue, whatever the publishers do)."""
        if not self._log_pubs or not self._logs[0]:
            return
        now = self._now()
        if due_only and len(self._logs[0]) < LOG_TICKS and now - self._logged_at < self._log_every_s:
            return
        self._logged_at = now
        for b, i in enumerate(self.ids):
            payload = encode(StateLog(agent=i, states=self._logs[b]))
            if block:
                self.bus.put(self.keys.log(i), payload, block=True)
            else:
                self._log_pubs[b].put(payload)
            self._logs[b] = []

    def _act(
        self,
        k: int,
        obs: Observation,
        nbrs: Neighbours,
        nbr_ids: list[list[int]],
        dt: float,
        halted: bool = False,
        sensed: Sensed | None = None,
    ) -> None:
        cmd = self.core.act(obs, nbrs, dt, sensed, predict=False)  # the plants integrate (command below)
        b = len(self.ids)
        self.halted = halted
        if halted:
            v, w = np.zeros(b), np.zeros(b)
            u = halt_inputs(self._plant_rows, obs.state if obs.state is not None else obs.q, dt)
        else:
            v, w = cmd.v, cmd.omega
            u = cmd.plant_inputs()  # limited (and filtered); (F, tau) for dynamic unicycles
        self.plants.command(*u, dt)
        self.last_v, self.last_w, self.last_tick, self.last_u = v, w, k, u
        self._note_applied(cmd, halted)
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

    def _note_applied(self, cmd: Commands, halted: bool) -> None:
        """What the state messages report besides the law's (v, omega): the inputs the safety filter
        let through (or the dynamic unicycles' measured velocities), and what the filter did."""
        if cmd.safety is None and cmd.force is None:
            return
        if halted:
            self.last_applied = [[0.0, 0.0] for _ in self.ids]
        else:
            self.last_applied = [[float(a), float(c)] for a, c in zip(cmd.v_applied, cmd.omega_applied, strict=True)]
        if cmd.safety is not None:
            self.last_safety = (cmd.safety.active, cmd.safety.feasible)

    def hold(self, seconds: float) -> None:
        """The robots keep their last input (a realtime tick came whole periods late); halted
        robots keep standing (a dynamic unicycle brakes over `seconds`)."""
        if self.halted:
            state = self.plants.state
            self.plants.command(*halt_inputs(self._plant_rows, state, seconds), seconds)
            return
        self.plants.command(*self.last_u, seconds)

    # lockstep

    def begin_lockstep(self, tick: Tick, desired: DesiredStates | None = None, sample: int = 0) -> Observation:
        """Perturbations due, own errors, publish the tick-k states; note whose states are awaited.
        `desired`: the desired states over a grid whose sample `sample` is tick.t (else evaluated at t)."""
        self.current_k = tick.k
        self.e_rate = None  # this tick's e_i' follows the neighbour choice (stage 1)
        self._perturb(tick.t, tick.k, [tuple(p) for p in tick.perturbations])  # type: ignore[misc]
        obs = self.core.observe(tick.t, self.plants.state, desired, sample)
        self._publish(tick.k, tick.t, obs)
        jumps = {a: math.hypot(dx, dy) for a, dx, dy in tick.perturbations}
        self._required = self._required_at(tick.k, obs, jumps)
        need = set().union(*self._required) & self.peers.alive
        self.waiting = (tick.k, 0, {j for j in need if self.peers.at_tick(j, tick.k) is None})
        return obs

    def missing_at(self, tick: Tick) -> set[int]:
        return set() if self.waiting is None else self.waiting[2]

    def _required_at(self, k: int, obs: Observation, jumps: dict[int, float]) -> list[set[int]]:
        """Robots whose tick-k state each robot waits for (swarm/runtime/node/reach.py)."""
        rg = self.view.range
        if rg is None or rg.cell_m is None:
            xy = obs.q[:, :2].tolist()
            return [
                lockstep_required(i, k, (x, y), jumps, self.view, self.peers)
                for i, (x, y) in zip(self.ids, xy, strict=True)
            ]
        if k > 2:
            self.peers.forget_silent(k)  # only robots heard lately can matter
        return required_in_cells(self.ids, k, obs.q[:, :2], jumps, self.view, self.peers)

    def choose_lockstep(self, tick: Tick, obs: Observation) -> Choice:
        """Each robot's neighbours from the tick-k states (and, with the safety filter, the robots it
        senses). A two-exchange formation then publishes its e_i' and waits for the neighbours'
        (missing_at says whose are still missing); act_lockstep finishes the tick."""
        self.waiting = None
        self._was_of = None  # the candidates change in place below
        gots = []
        for b in range(len(self.ids)):
            got = {j: s for j in self._required[b] & self.peers.alive if (s := self.peers.at_tick(j, tick.k))}
            if self.view.safety is not None:  # it waited for every robot it may sense, coupled or not
                got = {j: s for j, s in got.items() if self.view.may_couple(self.ids[b], j)}
            gots.append(got)
        if self.view.range is not None:
            self._candidates_in_range(obs.q[:, :2], gots)
            chosen = [[(j, got[j]) for j in sorted(c)] for got, c in zip(gots, self.candidates, strict=True)]
        else:
            chosen = [[(j, got[j]) for j in sorted(got)] for got in gots]
        rows = [[(j - 1, s.e_x, s.e_y, s.theta_e) for j, s in row] for row in chosen]
        theta = [[s.theta for _, s in row] for row in chosen]  # the Chapter 3 laws rotate e_j by theta_j
        rates = [[padded(s.error_rate, 3) for _, s in row] for row in chosen] if self._rates else None
        nbrs = Neighbours.from_lists(rows, theta=theta, error_rate=rates)
        sensed = self._sensed_at_tick(tick.k, obs) if self.view.safety is not None else None
        if self.two_exchanges:
            self.e_rate = self.core.act_speed(obs, nbrs).e_rate
            self._publish(tick.k, tick.t, obs, stage=1)
            need = {j for row in chosen for j, _ in row} & self.peers.alive
            self.waiting = (tick.k, 1, {j for j in need if self.peers.at_stage(j, tick.k, 1) is None})
        return Choice(chosen, nbrs, sensed)

    def _candidates_in_range(self, xy: np.ndarray, gots: list[dict[int, AgentState]]) -> None:
        """Each robot's candidates: the range rule with hysteresis (swarm.core.step.in_range_of) on
        the tick-k states it has, all robots in one call (per pair the same arithmetic as one by one)."""
        rg = self.view.range
        assert rg is not None
        width = max((len(g) for g in gots), default=0)
        if width == 0:
            for b in range(len(gots)):
                self.candidates[b] = set()
            return
        ids = [sorted(g) for g in gots]
        flat: list[float] = []
        was: list[bool] = []
        for b, (got, row) in enumerate(zip(gots, ids, strict=True)):
            prev = self.candidates[b]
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
            self.candidates[b] = {j for j, kept in zip(row, keep_b, strict=False) if kept}  # the padding cut off

    def act_lockstep(self, tick: Tick, obs: Observation, choice: Choice) -> None:
        """Act over one period on the chosen neighbours (with their e_j' if the formation exchanges twice)."""
        self.waiting = None
        nbrs = choice.nbrs
        if self.two_exchanges:
            rates = []
            for row in choice.chosen:  # a neighbour silent since its first exchange couples with e_j' = 0
                got = [self.peers.at_stage(j, tick.k, 1) for j, _ in row]
                rates.append([padded(s.e_rate, 2) if s is not None else [0.0, 0.0] for s in got])
            nbrs = nbrs.with_e_rate(rates)
        ids = [[j for j, _ in row] for row in choice.chosen]
        self._act(tick.k, obs, nbrs, ids, self.view.period_s, sensed=choice.sensed)

    def _sensed_at_tick(self, k: int, obs: Observation) -> Sensed:
        """The tick-k positions of the robots this node waited for and of its own robots: what each
        robot's safety filter sees (those within the sensing radius, by increasing id)."""
        assert self.view.safety is not None
        pos: dict[int, tuple[float, float]] = {}
        for j in set().union(*self._required) & self.peers.alive:
            if (s := self.peers.at_tick(j, k)) is not None:
                pos[j] = (s.x, s.y)
        for b, i in enumerate(self.ids):  # the very numbers it published for tick k
            pos[i] = (float(obs.q[b, 0]), float(obs.q[b, 1]))
        order = sorted(pos)
        xy = np.array([pos[j] for j in order], dtype=float)
        at = {j: n for n, j in enumerate(order)}
        own = np.array([at[i] for i in self.ids], dtype=np.int64)
        return Sensed.nearby(obs.q, xy, self.view.safety.sensing_radius_m, own)

    # realtime

    def _was(self) -> np.ndarray:
        """The previous candidates as (B, N + 1) booleans by id (kept from the last realtime tick)."""
        c = self._was_of
        if c is not None and c[0] is self.candidates:
            return c[1]
        was = np.zeros((len(self.ids), self.view.size + 1), dtype=bool)
        for b, ids in enumerate(self.candidates):
            was[b, list(ids)] = True
        return was

    def _desired_at(self, k: int) -> tuple[DesiredStates, int]:
        """The desired states of tick k (t_k = k * period) from a grid of DESIRED_AHEAD ticks
        evaluated in one call, as lockstep windows do: the reference costs a fraction per tick."""
        c = self._desired
        if c is None or c[0] is not self.core or not c[1] <= k < c[1] + DESIRED_AHEAD:
            c = (self.core, k, self.core.desired(np.arange(k, k + DESIRED_AHEAD) * self.view.period_s))
            self._desired = c
        return c[2], k - c[1]

    def realtime_tick(self, k: int, t: float, halted: bool = False) -> None:
        """One realtime tick; `halted`: the robots stand still (v = omega = 0) but keep publishing."""
        self.current_k = k
        self._perturb(t, k, [])
        obs = self.core.observe(t, self.plants.state, *self._desired_at(k))
        self._drain()
        fresh = self.peers.fresh(t, self.options.max_age_s)
        heard = Heard.of(fresh, self.view.size, self._rates)
        rg = self.view.range
        b = len(self.ids)
        cand, chosen = realtime_choice(
            self._own,
            obs.q[:, :2],
            heard,
            self._was(),
            self._may,
            rg.radius_m if rg else None,
            rg.hysteresis_m if rg else 0.0,
        )
        self.candidates = [row for row in cand.per_robot(heard.ids[cand.k], b)]  # by increasing id
        was = np.zeros((b, self.view.size + 1), dtype=bool)
        was[cand.b, heard.ids[cand.k]] = True
        self._was_of = (self.candidates, was)
        if halted:
            chosen = Pairs.empty()
        ages = t - heard.t[chosen.k]
        self.nbr_age_max = np.zeros(b)
        np.maximum.at(self.nbr_age_max, chosen.b, ages)
        self.health.nbr_ages.extend(ages.tolist())
        nbrs, nbr_ids = slots(chosen, b, heard)  # with the latest e_j' heard, if the law steers on them
        sensed = None
        if self.view.safety is not None:
            at = {int(j): n for n, j in enumerate(heard.ids)}
            own = np.array([at.get(i, -1) for i in self.ids], dtype=np.int64)
            sensed = Sensed.nearby(obs.q, heard.xy, self.view.safety.sensing_radius_m, own, t - heard.t)
        if self.two_exchanges:
            self.e_rate = self.core.act_speed(obs, nbrs).e_rate
        self._act(k, obs, nbrs, nbr_ids, self.view.period_s, halted, sensed)
        self._publish(k, t, obs)
        self.flush_log(due_only=True)
        # The plant was commanded inside _act; the published state is the one at t_k with u_k.


@dataclass(frozen=True)
class Choice:
    """A lockstep tick between the neighbour choice and the act: who (with their tick-k states), the
    slots built from them, and what the safety filter senses."""

    chosen: list[list[tuple[int, AgentState]]]
    nbrs: Neighbours
    sensed: Sensed | None


def _forward(soon: Callable[..., None], handler: Callable[..., None], agent: int) -> Callable[[Any], None]:
    return lambda query: soon(handler, agent, query)
