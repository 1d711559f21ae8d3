"""The formation as the dashboard sees it: pure (no I/O, no clock, no Rerun).

Feed it decoded messages (on_reference, on_state, on_metrics, on_event, on_alive); it keeps
each robot's latest state, and whenever every live robot has reached a new tick it computes the
formation's mutual edges (swarm.core.graph.mutual_id_pairs), the largest coordination error
max ||sigma_ij|| = max ||e_i - e_j||, and the virtual centre. From the supervisor's metrics it
keeps I, V, the closest pair's distance and the robots whose safety filter acted; from each
state, whether that robot's filter changed its input (and met every barrier). take() hands over,
as columns (a swarm.io.dashboard.batch.Batch), everything to log since the last take.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np

from swarm.core.geometry import FloatArray
from swarm.core.graph import mutual_id_pairs
from swarm.core.reference import centre_state
from swarm.io.dashboard.batch import (
    Batch,
    CoordinationRows,
    Edges,
    GraphFrame,
    Layout,
    MetricRows,
    TextRow,
    robot_rows,
    safety_code,
    summary_row,
)
from swarm.runtime.protocol.messages import AgentState, Event, Metrics, Reference
from swarm.scenario import Scenario

#: Past this many robots the dashboard summarises the formation instead of drawing each robot's own
#: entities: those cost ~0.9 ms of Rerun logging per robot and batch, and a thousand robots drawn
#: four times a second needed more than three cores (the sink's write, timed on this machine).
PER_ROBOT_MAX = 50
HULL_ABOVE = 32  # sigma_max: past this many robots, over the corners of their errors' hull only
GRAPH_EVERY_S = 0.1  # the graph is re-logged when it changes, and at least this often (mission time)
EDGE_EVENTS = ("edge-added", "edge-removed")
WARN_EVENTS = ("perturbation", "agent-left", "messages-dropped")


def mutual_edges(states: Mapping[int, AgentState]) -> Edges:
    """The edges (i < j) between these robots that both ends list among their neighbours
    (swarm.core.graph.mutual_id_pairs of their lists), in order."""
    return mutual_id_pairs({a: s.neighbours for a, s in states.items()})


def sigma_max(errors: FloatArray) -> float:
    """max over pairs of ||e_i - e_j|| for tracking errors (N, 2); 0 for fewer than two robots."""
    e = np.asarray(errors, dtype=float).reshape(-1, 2)
    if len(e) < 2:
        return 0.0
    if len(e) > HULL_ABOVE:
        e = convex_hull(e)  # the farthest pair is two of its corners: 35 -> 0.4 ms at 1000 robots
    return float(np.linalg.norm(e[:, None, :] - e[None, :, :], axis=-1).max())


def convex_hull(points: FloatArray) -> FloatArray:
    """The corners of the convex hull of points (N, 2) (Andrew's monotone chain; collinear points
    on an edge left out); all the distinct points if there are fewer than three."""
    pts = sorted(set(map(tuple, np.asarray(points, dtype=float).tolist())))
    if len(pts) < 3:
        return np.array(pts, dtype=float).reshape(-1, 2)

    def chain(seq: Iterable[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for x, y in seq:
            while len(out) >= 2:
                (ax, ay), (bx, by) = out[-2], out[-1]
                if (bx - ax) * (y - ay) - (by - ay) * (x - ax) > 0:
                    break
                out.pop()
            out.append((x, y))
        return out

    lower, upper = chain(pts), chain(reversed(pts))
    return np.array(lower[:-1] + upper[:-1], dtype=float)


def scene_extent(s: Scenario) -> float:
    """The size of the plane scene [m]: reference path, shape and initial positions."""
    t = np.linspace(0.0, s.duration_s, 200)
    box = np.concatenate([centre_state(s.reference.trajectory, t).p, s.initial_states[:, :2]])
    return max(0.1, float(np.ptp(box, axis=0).max()))


def safety_distance(s: Scenario | None) -> float | None:
    """d_s [m] of the scenario's [safety] section; None without one (or before a reference)."""
    return None if s is None or s.safety is None else float(s.safety.safety_distance_m)


def event_text(ev: Event) -> TextRow:
    detail = ", ".join(f"{k}={v}" for k, v in ev.detail.items())
    level = "WARN" if ev.kind in WARN_EVENTS else "INFO"
    return TextRow(ev.t, f"{ev.kind} {ev.agents} {detail}".strip(), level)


class FormationModel:
    """Latest pose and errors per robot, the formation's edges, sigma, centre, I, closest pair."""

    def __init__(self) -> None:
        self.scenario: Scenario | None = None
        self.mode = "realtime"
        self.period_s = 0.02
        self.steps: int | None = None  # the last tick of the mission, once a reference is known
        self.extent = 1.0
        self.latest: dict[int, AgentState] = {}
        self.alive: set[int] = set()
        self.tick = -1  # the last tick every live robot had reached
        self.edges: Edges = ()
        self.sigma_max = 0.0
        self.centre = (math.nan, math.nan)
        self.I = math.nan
        self.min_distance = math.nan  # the closest pair's distance at the latest metrics, NaN if unknown
        self.min_pair: tuple[int, ...] = ()
        self.safety_active: tuple[int, ...] = ()  # robots whose filter acted, at the latest metrics
        self.states = 0  # states accepted
        self._graph_t = -math.inf
        self._t_last = 0.0
        self._size = 0
        self._layout: Layout | None = None
        self._robots: dict[int, list[tuple[float, ...]]] = {}
        self._coord: list[tuple[float, ...]] = []
        self._graphs: list[GraphFrame] = []
        self._metrics: list[tuple[float, ...]] = []
        self._texts: list[TextRow] = []
        self._edge_events = 0  # a large formation's edge events since the last take

    @property
    def large(self) -> bool:
        """More robots than PER_ROBOT_MAX: summarised, and coordinated once per batch of states."""
        return self._size > PER_ROBOT_MAX

    # ---- input ----

    def on_reference(self, msg: Reference) -> None:
        """A (new) reference: raises ValueError (pydantic's) if its scenario is not valid."""
        scenario = Scenario.model_validate_json(msg.scenario_json)
        d_s = safety_distance(scenario)
        relayout = (
            scenario.size != self._size
            or (d_s is None) != (safety_distance(self.scenario) is None)  # the safety plot comes or goes
            or (self._layout is not None and self._layout.relayout)
        )
        self.scenario, self.mode, self._size = scenario, msg.mode, scenario.size
        self.extent = scene_extent(scenario)
        self.period_s = msg.period_s or scenario.dt_s
        self.steps = int(math.floor(scenario.duration_s / self.period_s + 1e-9))
        t = np.linspace(0.0, scenario.duration_s, max(2, int(scenario.duration_s * 10)))
        path = centre_state(scenario.reference.trajectory, t).p
        self._layout = Layout(scenario.size, self.extent, path, relayout, d_s)
        text = f"reference revision {msg.revision} ({scenario.name}, {msg.mode}, period {self.period_s * 1e3:g} ms)"
        self._texts.append(TextRow(self._t_last, text, "INFO"))

    def on_state(self, s: AgentState, coordinate: bool = True) -> bool:
        """Take one robot's state; False if it is outside the mission (before tick 0, after the last)
        or the second exchange of a tick already drawn (stage 1: the same pose, with e_i').
        coordinate=False: the caller calls coordinate() once after a batch of states."""
        if s.tick < 0 or s.stage > 0 or (self.steps is not None and s.tick > self.steps):
            return False
        rate = 1.0 / s.loop_period_s if s.loop_period_s > 0 else math.nan
        self._robots.setdefault(s.agent, []).append(
            (s.t, s.tick, s.x, s.y, s.theta, s.e_x, s.e_y, rate, 1e3 * s.nbr_age_max_s, safety_code(s))
        )
        self.latest[s.agent] = s
        self._t_last = max(self._t_last, s.t)
        self.states += 1
        if coordinate:
            self.coordinate()
        return True

    def on_metrics(self, m: Metrics) -> None:
        self.I = m.I
        known = m.min_distance_m >= 0  # -1: fewer than two robots, or a supervisor that does not say
        self.min_distance = m.min_distance_m if known else math.nan
        self.min_pair = tuple(m.min_pair) if known else ()
        self.safety_active = tuple(m.safety_active)
        d_s = safety_distance(self.scenario)
        active = float(len(m.safety_active)) if d_s is not None or m.safety_active else math.nan
        row = (m.t, m.tick, m.I, m.V, float(m.components), self.min_distance, math.nan if d_s is None else d_s, active)
        self._metrics.append(row)

    def on_event(self, ev: Event) -> None:
        """An event as a line of the event log; in a large formation the graph's edge events (about
        a thousand a second with a thousand robots: each line costs Rerun ~60 µs) are counted, and
        each take logs one line of how many there were."""
        if self.large and ev.kind in EDGE_EVENTS:
            self._edge_events += 1
            self._t_last = max(self._t_last, ev.t)
            return
        self._texts.append(event_text(ev))

    def note(self, text: str, level: str = "INFO") -> None:
        """A line of the dashboard's own in the recording's event log (e.g. that it decimates)."""
        self._texts.append(TextRow(self._t_last, text, level))

    def on_alive(self, agent: int, alive: bool) -> None:
        if alive:
            self.alive.add(agent)
        else:
            self.alive.discard(agent)
            self.coordinate()  # the robots still there may all be past the last tick already

    # ---- derived ----

    def coordinate(self) -> None:
        """When every live robot has reached a new tick: sigma and the centre; the graph when it changes."""
        if not self.alive or not self.alive <= self.latest.keys():
            return  # a live robot has sent no state of the mission yet
        live = {a: self.latest[a] for a in self.alive}
        k = min(s.tick for s in live.values())
        if k <= self.tick:
            return
        self.tick = k
        t = min(s.t for s in live.values())
        edges = mutual_edges(live)
        if edges != self.edges or t - self._graph_t >= GRAPH_EVERY_S:
            self.edges, self._graph_t = edges, t
            seg = np.array([[[live[a].x, live[a].y], [live[b].x, live[b].y]] for a, b in edges], dtype=float)
            self._graphs.append(GraphFrame(t, k, edges, seg.reshape(-1, 2, 2)))
        self.sigma_max = sigma_max(np.array([[s.e_x, s.e_y] for s in live.values()]))
        if self.scenario is not None:
            c = centre_state(self.scenario.reference.trajectory, np.array([t]))
            self.centre = (float(c.p[0, 0]), float(c.p[0, 1]))
        self._coord.append((t, k, self.sigma_max, *self.centre))

    # ---- output ----

    def take(self) -> Batch:
        """Everything to log since the last take (then forgotten here). A large formation is
        coordinated here, once per take, not at every state (one coordination costs ~1.6 ms at a
        thousand robots)."""
        if self.large:
            self.coordinate()
        b = Batch(
            lockstep=self.mode == "lockstep",
            extent=self.extent,
            large=self.large,
            safety_distance=safety_distance(self.scenario),
            layout=self._layout,
        )
        self._layout = None
        live = {a: self.latest[a] for a in self.alive if a in self.latest}
        if self.large and self._robots and live:
            b.summary = summary_row(live)
        if self.large:  # one array of every robot's rows (the sink draws them as one trail)
            every = [row for rows in self._robots.values() for row in rows]
            if every:
                b.everyone = robot_rows(np.array(every, dtype=float))
        else:
            for i, rows in self._robots.items():
                if rows:
                    b.robots[i] = robot_rows(np.array(rows, dtype=float))
        self._robots = {}
        if self._coord:
            c = np.array(self._coord, dtype=float)
            b.coordination = CoordinationRows(c[:, 0], c[:, 1].astype(np.int64), c[:, 2], c[:, 3:5])
            self._coord = []
        if self._metrics:
            m = np.array(self._metrics, dtype=float)
            b.metrics = MetricRows(
                m[:, 0], m[:, 1].astype(np.int64), m[:, 2], m[:, 3], m[:, 4], m[:, 5], m[:, 6], m[:, 7]
            )
            self._metrics = []
        b.graphs, self._graphs = self._graphs, []
        if self._edge_events:
            self._texts.append(TextRow(self._t_last, f"{self._edge_events} edges added or removed", "INFO"))
            self._edge_events = 0
        b.texts, self._texts = self._texts, []
        return b
