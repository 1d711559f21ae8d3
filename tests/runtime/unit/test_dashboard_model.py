"""The dashboard without Zenoh or processes: the pure model, the bus source, the Rerun sink."""

from __future__ import annotations

import asyncio
import collections
import math
import uuid
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb

from swarm.core.graph import edge_list, mutual
from swarm.core.reference import centre_state
from swarm.io.dashboard import (
    Batch,
    BusSource,
    Dashboard,
    FormationModel,
    RerunSink,
    blueprint,
    mutual_edges,
    sigma_max,
)
from swarm.io.dashboard.batch import SAFETY_ACTIVE, SAFETY_INFEASIBLE, SAFETY_OFF
from swarm.io.dashboard.blueprint import SAFETY_ACTIVE_RGB, SAFETY_INFEASIBLE_RGB
from swarm.io.dashboard.model import PER_ROBOT_MAX
from swarm.runtime.bus import MemoryNetwork
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import (
    AgentState,
    Control,
    Decoder,
    Event,
    Metrics,
    Reference,
    encode,
)
from swarm.scenario import load_scenario
from swarm.scenario.demo import lattice_demo

SCENARIO = load_scenario("thesis-4.3.1")  # 3 robots, dt 2 ms, 50 s
KEYS = Keys("f")


def state(agent: int, tick: int, *, nbrs: tuple[int, ...] = (), e: tuple[float, float] = (0.0, 0.0)) -> AgentState:
    return AgentState(
        agent=agent,
        seq=tick,
        tick=tick,
        t=0.002 * tick,
        x=float(agent),
        y=2.0 * agent,
        theta=0.1 * agent,
        e_x=e[0],
        e_y=e[1],
        theta_e=0.0,
        neighbours=list(nbrs),
        loop_period_s=0.02,
        nbr_age_max_s=0.004,
    )


def reference(mode: str = "lockstep", revision: int = 1) -> Reference:
    return Reference(revision=revision, scenario_json=SCENARIO.model_dump_json(), mode=mode, period_s=0.002)


def metrics(tick: int, I: float) -> Metrics:
    return Metrics(
        t=0.002 * tick,
        tick=tick,
        alive=[1, 2, 3],
        I=I,
        V=2 * I,
        components=1,
        edges=[],
        e_norm={},
        loop_period_s={},
        deadline_misses={},
        nbr_age_max_s={},
        dropped={},
    )


def model_with(*agents: int) -> FormationModel:
    m = FormationModel()
    m.on_reference(reference())
    for a in agents:
        m.on_alive(a, True)
    return m


# ---- the model ----


def test_edges_are_the_mutual_ones_only() -> None:
    m = model_with(1, 2, 3)
    m.on_state(state(1, 0, nbrs=(2, 3)))  # 1 lists 2 and 3
    m.on_state(state(2, 0, nbrs=(1, 3)))  # 2 lists 1 and 3
    m.on_state(state(3, 0, nbrs=(4,)))  # 3 lists nobody there: 1-3 and 2-3 are one-sided
    assert m.edges == ((1, 2),)
    (g,) = m.take().graphs
    assert g.edges == ((1, 2),) and g.tick == 0
    np.testing.assert_allclose(g.segments, [[[1.0, 2.0], [2.0, 4.0]]])


def test_mutual_edges_is_swarm_core_graph_mutual() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        listed = rng.random((6, 6)) < 0.5
        np.fill_diagonal(listed, False)
        ids = [2, 3, 5, 7, 11, 13]
        states = {a: state(a, 0, nbrs=tuple(ids[j] for j in np.flatnonzero(listed[k]))) for k, a in enumerate(ids)}
        expected = tuple((ids[i], ids[j]) for i, j in edge_list(mutual(listed)))
        assert mutual_edges(states) == expected


def test_sigma_centre_and_I_from_known_states() -> None:
    m = model_with(1, 2, 3)
    m.on_state(state(1, 10, e=(0.0, 0.0)))
    m.on_state(state(2, 10, e=(3.0, 4.0)))
    assert m.tick == -1  # robot 3 has not reached tick 10 yet
    m.on_state(state(3, 10, e=(1.0, 0.0)))
    assert m.tick == 10
    assert m.sigma_max == pytest.approx(5.0)  # ||e_1 - e_2||
    c = centre_state(SCENARIO.reference.trajectory, np.array([0.02])).p[0]
    assert m.centre == pytest.approx((c[0], c[1]))
    m.on_metrics(metrics(10, 0.25))
    assert m.I == 0.25
    b = m.take()
    assert b.coordination is not None
    np.testing.assert_allclose(b.coordination.sigma_max, [5.0])
    np.testing.assert_allclose(b.coordination.centre, [c])
    assert b.metrics is not None and b.metrics.I.tolist() == [0.25] and b.metrics.V.tolist() == [0.5]
    assert sigma_max(np.zeros((1, 2))) == 0.0


def test_a_robot_leaving_releases_the_others() -> None:
    m = model_with(1, 2)
    m.on_state(state(1, 0))
    m.on_state(state(2, 0))
    m.on_state(state(1, 1))
    assert m.tick == 0
    m.on_alive(2, False)
    assert m.tick == 1


def test_batches_hold_each_tick_once_and_outside_ticks_are_dropped() -> None:
    m = model_with(1)
    assert m.steps == 25_000
    assert not m.on_state(state(1, -1)) and not m.on_state(state(1, 25_001))
    for k in range(5):
        assert m.on_state(state(1, k, e=(0.1, -0.2)))
    m.on_event(Event(t=0.004, kind="perturbation", agents=[1], detail={"dx_m": 1.0}))
    b = m.take()
    assert b.lockstep and b.layout is not None and b.layout.relayout and b.layout.size == 3
    r = b.robots[1]
    assert r.tick.tolist() == [0, 1, 2, 3, 4] and r.xy.shape == (5, 2)
    np.testing.assert_allclose(r.error, [[0.1, -0.2]] * 5)
    np.testing.assert_allclose(r.rate_hz, 50.0)
    assert [t.text for t in b.texts][-1] == "perturbation [1] dx_m=1.0" and b.texts[-1].level == "WARN"
    assert b.texts[0].text.startswith("reference revision 1 (thesis-4.3.1, lockstep, period 2 ms)")
    assert m.take().empty
    m.on_reference(reference(revision=2))  # same size: no new layout
    lay = m.take().layout
    assert lay is not None and not lay.relayout


# ---- the source over an in-memory bus ----


def test_source_feeds_the_model_and_announces_ready() -> None:
    net = MemoryNetwork()
    other = net.session()
    events = other.inbox(KEYS.events)
    model = FormationModel()
    src = BusSource(net.session(), "f", model)
    src.open()
    (ready,) = [Decoder(Event).decode(s.payload) for s in events.drain()]
    assert ready.kind == "ready" and ready.detail == {"who": "dashboard"}
    for a in (1, 2):
        other.token(KEYS.alive(a))
    other.put(KEYS.reference, encode(reference()))
    other.put(KEYS.state(1), encode(state(1, 0, nbrs=(2,))))
    other.put(KEYS.cell_state((0, 1), 2), encode(state(2, 0, nbrs=(1,))))  # a partitioned key space
    other.put(KEYS.state(3), encode(state(1, 1)))  # robot 1's state on robot 3's key
    other.put(KEYS.state(2), b"garbage")
    other.put(KEYS.metrics, encode(metrics(0, 1.5)))
    other.put(KEYS.events, encode(Event(t=0.0, kind="run-started")))
    assert src.waiting
    assert src.poll() > 0
    assert model.scenario is not None and model.alive == {1, 2}
    assert model.states == 2 and model.edges == ((1, 2),) and model.I == 1.5
    assert src.dropped == collections.Counter({"wrong_sender": 1, "malformed": 1})
    assert src.run_started and not src.waiting and not src.finished
    texts = [t.text for t in model.take().texts]
    assert "run-started []" in texts and not any(t.startswith("ready") for t in texts)
    other.put(KEYS.control, encode(Control(command="stop", reason="done")))
    src.poll()
    assert src.finished and src.stop_reason == "done"
    src.close()
    other.put(KEYS.state(1), encode(state(1, 1)))
    assert src.poll() == 0 and model.states == 2


def test_source_ignores_another_runs_stop() -> None:
    net = MemoryNetwork()
    other = net.session()
    src = BusSource(net.session(), "f", FormationModel())
    src.open()
    ref: Any = reference()
    ref.run = "B"
    other.put(KEYS.reference, encode(ref))
    for run in ("A", "B"):
        stop: Any = Control(command="stop", reason=run)
        stop.run = run
        other.put(KEYS.control, encode(stop))
        src.poll()
        assert src.finished == (run == "B")
    assert src.run_id == "B" and src.stop_reason == "B" and src.dropped["other_run"] == 1


def test_source_asks_the_supervisor_for_the_reference() -> None:
    net = MemoryNetwork()
    supervisor = net.session()
    supervisor.queryable(KEYS.reference, lambda q: q.reply(KEYS.reference, encode(reference("realtime"))))
    model = FormationModel()
    src = BusSource(net.session(), "f", model)
    asyncio.run(asyncio.wait_for(src.fetch_reference(), 5))
    assert model.scenario is not None and model.mode == "realtime"


class ListSink:
    def __init__(self) -> None:
        self.batches: list[Batch] = []
        self.flushes = 0

    def write(self, batch: Batch) -> None:
        self.batches.append(batch)

    def flush(self) -> None:
        self.flushes += 1


def test_dashboard_stops_by_itself_on_control_stop() -> None:
    net = MemoryNetwork()
    other = net.session()
    other.token(KEYS.alive(1))
    sink = ListSink()
    dash = Dashboard(net.session(), "f", sink, poll_s=0.005, batch_s=0.02, quiet_s=0.05)

    async def drive() -> None:
        task = asyncio.create_task(dash.run())
        await asyncio.sleep(0.02)
        other.put(KEYS.reference, encode(reference()))
        for k in range(20):
            other.put(KEYS.state(1), encode(state(1, k)))
            await asyncio.sleep(0.002)
        other.put(KEYS.control, encode(Control(command="stop")))
        await asyncio.wait_for(task, 5)

    asyncio.run(drive())
    assert dash.states == 20 and sink.flushes >= 1
    ticks = [k for b in sink.batches for r in b.robots.values() for k in r.tick.tolist()]
    assert ticks == list(range(20))


# ---- the sink ----


def read_back(path: Path) -> tuple[collections.Counter[str], list[str], set[str]]:
    import rerun.chunk as rc

    reader = rc.RrdReader(path)
    (store,) = reader.recordings()
    rows: collections.Counter[str] = collections.Counter()
    texts: list[str] = []
    static: set[str] = set()
    for chunk in reader.stream(store=store):
        if "mission_time" not in chunk.timeline_names:
            static.add(chunk.entity_path)
            continue
        rows[chunk.entity_path] += chunk.num_rows
        if chunk.entity_path == "/events":
            for x in chunk.to_record_batch().column("TextLog:text").to_pylist():
                texts += [str(v) for v in x] if isinstance(x, list) else [str(x)]
    return rows, texts, static


def written(batch: Batch, path: Path) -> tuple[collections.Counter[str], list[str], set[str]]:
    """One batch through a RerunSink into the file at path, read back."""
    rec = rr.RecordingStream("swarm-test", recording_id=str(uuid.uuid4()))
    rec.set_sinks(rr.FileSink(str(path)))
    sink = RerunSink(rec)
    sink.write(batch)
    sink.close()
    return read_back(path)


def test_sink_writes_the_batches_to_a_valid_file(tmp_path: Path) -> None:
    m = model_with(1, 2)
    for k in range(7):
        m.on_state(state(1, k, nbrs=(2,)))
        m.on_state(state(2, k, nbrs=(1,)))
    m.on_metrics(metrics(3, 0.5))
    m.on_event(Event(t=0.006, kind="edge-added", agents=[1, 2]))
    path = tmp_path / "d.rrd"
    rec = rr.RecordingStream("swarm-test", recording_id=str(uuid.uuid4()))
    rec.set_sinks(rr.FileSink(str(path)))
    sink = RerunSink(rec)
    sink.write(m.take())
    for k in range(7, 10):
        m.on_state(state(1, k))
    sink.write(m.take())
    sink.close()
    rows, texts, static = read_back(path)
    for i, n in ((1, 10), (2, 7)):
        for entity in ("plane/robots", "plane/trails/actual", "plane/trails/desired", "errors/e_x", "loop/rate_hz"):
            assert rows[f"/{entity}/{i}"] == n, entity
    assert rows["/coordination/sigma_max"] == 7 and rows["/plane/centre"] == 7
    assert rows["/plane/graph"] >= 1 and rows["/metrics/I"] == 1 and rows["/metrics/components"] == 1
    assert "edge-added [1, 2]" in texts and any(t.startswith("reference revision 1") for t in texts)
    assert {"/plane/reference", "/errors/e_x/3", "/plane/robots/1"} <= static


def test_sink_indexes_ticks_in_lockstep_only(tmp_path: Path) -> None:
    calls: list[tuple[str, list[str]]] = []

    class Rec:
        def send_columns(self, entity: str, indexes: list[Any], columns: Any) -> None:
            calls.append((entity, [str(getattr(i, "timeline_name", lambda: "?")()) for i in indexes]))

        def __getattr__(self, name: str) -> Any:
            return lambda *a, **k: None

    m = FormationModel()
    m.on_alive(1, True)
    m.on_state(state(1, 0))
    b = m.take()
    assert not b.lockstep and b.extent == 1.0 and not math.isnan(b.coordination.sigma_max[0])  # type: ignore[union-attr]
    RerunSink(Rec()).write(b)  # type: ignore[arg-type]
    b.lockstep = True
    RerunSink(Rec()).write(b)  # type: ignore[arg-type]
    by_entity = collections.defaultdict(list)
    for entity, timelines in calls:
        by_entity[entity].append(timelines)
    assert by_entity["plane/robots/1"] == [["mission_time"], ["mission_time", "tick"]]


def test_the_budget_gives_every_state_in_lockstep_and_small_formations_and_a_stride_past_it() -> None:
    from swarm.runtime.protocol.cadence import VIEW_BUDGET_HZ, view_stride

    assert view_stride(1000, 0.05, "lockstep") == 1
    assert view_stride(12, 0.02, "realtime") == 1
    assert view_stride(int(VIEW_BUDGET_HZ * 0.05), 0.05, "realtime") == 1  # exactly at the budget
    assert view_stride(1000, 0.05, "realtime") == math.ceil(20000 / VIEW_BUDGET_HZ)
    assert view_stride(1001, 0.05, "realtime") == math.ceil(20020 / VIEW_BUDGET_HZ)


def test_past_its_budget_the_source_draws_the_robots_view_states_and_says_so(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Realtime, robots x rate above VIEW_BUDGET_HZ: no subscription to the states any more; each
    robot's view key gives its every n-th state, none twice, from its own robot only; the ticks in
    between are counted and the recording's log says so. A lockstep reference brings the states back."""
    import swarm.runtime.protocol.cadence as cadence

    monkeypatch.setattr(cadence, "VIEW_BUDGET_HZ", 500.0)  # 3 robots at 500 Hz: every 3rd state
    net = MemoryNetwork()
    other = net.session()
    model = FormationModel()
    src = BusSource(net.session(), "f", model)
    src.open()
    for a in (1, 2, 3):
        model.on_alive(a, True)

    other.put(KEYS.reference, encode(reference("realtime")))
    src.poll()
    assert src.stride == 3
    other.put(KEYS.state(1), encode(state(1, 50)))  # no longer heard
    for k in range(0, 10, 3):
        for a in (1, 2, 3):
            other.put(KEYS.view(a), encode(state(a, k)))
    other.put(KEYS.view(2), encode(state(3, 12)))  # robot 3's state on robot 2's key: dropped
    other.put(KEYS.view(1), encode(state(1, 6)))  # drawn already
    src.poll()
    b = model.take()
    assert {i: list(rows.tick) for i, rows in b.robots.items()} == {a: [0, 3, 6, 9] for a in (1, 2, 3)}
    assert b.coordination is not None and list(b.coordination.tick) == [9]  # once per poll, not per state
    assert src.decimated == 3 * 6 and src.dropped["wrong_sender"] == 1
    assert any("view keys, 1 state in 3" in row.text for row in b.texts)

    other.put(KEYS.reference, encode(reference("lockstep", revision=2)))
    src.poll()
    assert src.stride == 1
    other.put(KEYS.state(1), encode(state(1, 13)))
    other.put(KEYS.view(1), encode(state(1, 14)))  # no longer heard
    src.poll()
    assert list(model.take().robots[1].tick) == [13]


# ---- a large formation: summarised ----

LARGE = lattice_demo(n=60, duration_s=5.0)  # past PER_ROBOT_MAX


def large_model(mode: str = "realtime") -> FormationModel:
    m = FormationModel()
    m.on_reference(Reference(revision=1, scenario_json=LARGE.model_dump_json(), mode=mode, period_s=0.05))
    for a in range(1, LARGE.size + 1):
        m.on_alive(a, True)
    return m


def test_sigma_max_over_the_hull_is_the_brute_force_figure_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for trial in range(200):
        n = int(rng.integers(2, 300))
        e = rng.normal(size=(n, 2)) * rng.uniform(1e-6, 10.0)
        if trial % 3 == 0:
            e = np.round(e, 1)  # repeated and collinear points
        if trial % 7 == 0:
            e[:, 1] = 0.5  # all on one line
        brute = float(np.linalg.norm(e[:, None, :] - e[None, :, :], axis=-1).max())
        assert sigma_max(e) == brute, trial


def test_a_large_formation_is_summarised_and_coordinated_once_per_take() -> None:
    assert LARGE.size > PER_ROBOT_MAX
    m = large_model()
    for k in range(3):
        for a in range(1, LARGE.size + 1):
            m.on_state(state(a, k, e=(0.01 * a, 0.0)), coordinate=False)
    assert m.tick == -1  # nothing coordinated yet
    b = m.take()
    assert b.large and b.summary is not None and m.tick == 2
    assert b.coordination is not None and list(b.coordination.tick) == [2]
    s = b.summary
    assert list(s.ids) == list(range(1, LARGE.size + 1)) and s.tick == 2
    assert s.error_max == pytest.approx(0.01 * LARGE.size)
    assert s.error_median == pytest.approx(float(np.median(0.01 * np.arange(1, LARGE.size + 1))))
    assert s.rate_min_hz == pytest.approx(50.0) and s.nbr_age_max_ms == pytest.approx(4.0)
    assert m.take().summary is None  # nothing new: no summary row
    for j in (2, 3, 4):
        m.on_event(Event(t=0.1, kind="edge-added", agents=[1, j]))
    m.on_event(Event(t=0.1, kind="perturbation", agents=[5]))
    texts = [row.text for row in m.take().texts]
    assert texts == ["perturbation [5]", "3 edges added or removed"]  # edge events counted, not listed


def test_the_sink_draws_a_large_formation_in_a_few_entities(tmp_path: Path) -> None:
    m = large_model()
    for k in range(4):
        for a in range(1, LARGE.size + 1):
            m.on_state(state(a, k), coordinate=False)
    rows, _, static = written(m.take(), tmp_path / "large.rrd")
    assert rows["/plane/trails/actual"] == 4 and rows["/plane/trails/desired"] == 4  # one row per tick
    assert rows["/plane/robots"] == 1 and rows["/errors/norm/max"] == 1 and rows["/loop/rate_hz/min"] == 1
    assert not any(e.startswith(("/plane/robots/", "/errors/e_x", "/loop/rate_hz/1")) for e in rows)
    assert "/errors/norm/median" in static and not any(e.startswith("/errors/e_x/") for e in static)
    assert "errors" in series_origins(blueprint(LARGE.size))


# ---- proximity and the safety filter ----

SAFE = load_scenario("thesis-6.4-crossing")  # 12 robots, [safety] with d_s = 0.07 m
assert SAFE.safety is not None


def safe_reference(revision: int = 1) -> Reference:
    return Reference(revision=revision, scenario_json=SAFE.model_dump_json(), mode="lockstep", period_s=SAFE.dt_s)


def proximity(tick: int, d: float, pair: tuple[int, ...] = (), active: tuple[int, ...] = ()) -> Metrics:
    m = metrics(tick, 0.1)
    m.min_distance_m, m.min_pair, m.safety_active = d, list(pair), list(active)
    return m


def safe_state(agent: int, tick: int, active: bool = False, feasible: bool = True) -> AgentState:
    s = state(agent, tick)
    s.safety_active, s.safety_feasible = active, feasible
    return s


def test_min_distance_skips_unknowns_and_d_s_is_a_constant_line_with_safety() -> None:
    m = FormationModel()
    m.on_reference(safe_reference())
    lay = m.take().layout
    assert lay is not None and lay.relayout and lay.safety_distance == pytest.approx(0.07)
    m.on_metrics(proximity(0, -1.0))  # fewer than two robots: no distance
    m.on_metrics(proximity(1, 0.31, (2, 5), (2, 5, 7)))
    m.on_metrics(proximity(2, 0.12, (3, 4)))
    assert m.min_distance == 0.12 and m.min_pair == (3, 4) and m.safety_active == ()
    b = m.take()
    assert b.metrics is not None and b.safety_distance == pytest.approx(0.07)
    np.testing.assert_array_equal(b.metrics.min_distance, [np.nan, 0.31, 0.12])
    np.testing.assert_allclose(b.metrics.safety_distance, [0.07] * 3)
    np.testing.assert_array_equal(b.metrics.safety_active, [0.0, 3.0, 0.0])
    m.on_metrics(proximity(3, -1.0))
    assert math.isnan(m.min_distance) and not m.min_pair


def test_without_safety_there_is_no_d_s_line_and_no_activity_count() -> None:
    m = model_with(1, 2, 3)  # thesis-4.3.1: no [safety]
    assert m.take().layout.safety_distance is None  # type: ignore[union-attr]
    m.on_metrics(proximity(5, 0.8, (1, 2)))
    m.on_metrics(proximity(6, 0.7, (1, 2), (3,)))  # a filter acting after all: counted
    b = m.take()
    assert b.metrics is not None and b.safety_distance is None
    np.testing.assert_allclose(b.metrics.min_distance, [0.8, 0.7])
    assert np.isnan(b.metrics.safety_distance).all()
    np.testing.assert_array_equal(b.metrics.safety_active, [np.nan, 1.0])


def test_safety_coming_or_going_relayouts_the_blueprint() -> None:
    m = FormationModel()
    m.on_reference(safe_reference())
    m.take()
    m.on_reference(safe_reference(revision=2))  # same size, still [safety]: the same layout
    lay = m.take().layout
    assert lay is not None and not lay.relayout
    unsafe = SAFE.model_copy(update={"safety": None})  # same size, [safety] gone
    m.on_reference(Reference(revision=3, scenario_json=unsafe.model_dump_json(), mode="lockstep", period_s=SAFE.dt_s))
    lay = m.take().layout
    assert lay is not None and lay.relayout and lay.safety_distance is None
    m.on_reference(safe_reference(revision=4))  # and back
    lay = m.take().layout
    assert lay is not None and lay.relayout and lay.safety_distance == pytest.approx(0.07)


def test_robot_rows_carry_the_filters_state_per_tick() -> None:
    m = model_with(1)
    flags = [(False, True), (True, True), (True, False), (False, True)]
    for k, (active, feasible) in enumerate(flags):
        m.on_state(safe_state(1, k, active, feasible))
    assert m.latest[1].safety_active is False
    r = m.take().robots[1]
    assert r.safety.tolist() == [SAFETY_OFF, SAFETY_ACTIVE, SAFETY_INFEASIBLE, SAFETY_OFF]


def flat(rows: list[list[float]]) -> list[float]:
    return [v for row in rows for v in row]


def series_origins(bp: Any) -> list[str]:
    """The origins of a blueprint's time-series views."""
    found: list[str] = []

    def walk(c: Any) -> None:
        if isinstance(c, rrb.TimeSeriesView):
            found.append(str(c.origin))
        for child in getattr(c, "contents", None) or []:
            walk(child)

    walk(bp.root_container)
    return found


class RecordingRec:
    """A recording stream that keeps what is sent: entity -> [(ticks, columns)], and static logs."""

    def __init__(self) -> None:
        self.sent: dict[str, list[tuple[list[int], dict[str, list[Any]]]]] = collections.defaultdict(list)
        self.static: dict[str, Any] = {}
        self.blueprints: list[Any] = []

    def send_columns(self, entity: str, indexes: list[Any], columns: Any) -> None:
        by_name = {str(i.timeline_name()): i for i in indexes}
        ticks = by_name["tick"].as_arrow_array().to_pylist() if "tick" in by_name else []
        data = {}
        for col in columns:
            data[col.component_descriptor().component] = col.as_arrow_array().to_pylist()
        self.sent[entity].append((ticks, data))

    def log(self, entity: str, archetype: Any, static: bool = False) -> None:
        if static:
            self.static[entity] = archetype

    def send_blueprint(self, bp: Any) -> None:
        self.blueprints.append(bp)

    def __getattr__(self, name: str) -> Any:
        return lambda *a, **k: None


def test_sink_logs_min_distance_d_s_and_the_activity_count() -> None:
    m = FormationModel()
    m.on_reference(safe_reference())
    m.on_metrics(proximity(0, -1.0))
    m.on_metrics(proximity(10, 0.31, (2, 5), (2, 5, 7)))
    m.on_metrics(proximity(20, 0.12, (3, 4), (4,)))
    rec = RecordingRec()
    RerunSink(rec).write(m.take())  # type: ignore[arg-type]
    ((ticks, cols),) = rec.sent["proximity/min_distance"]
    assert ticks == [10, 20] and flat(cols["Scalars:scalars"]) == pytest.approx([0.31, 0.12])
    ((ticks, cols),) = rec.sent["proximity/safety_distance"]
    assert ticks == [0, 10, 20] and flat(cols["Scalars:scalars"]) == pytest.approx([0.07] * 3)
    ((ticks, cols),) = rec.sent["safety/active"]
    assert ticks == [0, 10, 20] and flat(cols["Scalars:scalars"]) == [0.0, 3.0, 1.0]
    assert {"proximity/min_distance", "proximity/safety_distance", "safety/active"} <= rec.static.keys()
    (bp,) = rec.blueprints
    assert {"proximity", "safety"} <= set(series_origins(bp))


def test_blueprint_has_the_proximity_plot_and_the_safety_plot_with_safety_only() -> None:
    assert "proximity" in series_origins(blueprint(3)) and "safety" not in series_origins(blueprint(3))
    assert {"proximity", "safety", "coordination"} <= set(series_origins(blueprint(3, safety=True)))


def test_sink_rings_robots_while_their_filter_acts() -> None:
    m = FormationModel()
    m.on_reference(safe_reference())
    m.on_alive(1, True)
    m.on_alive(2, True)
    rec = RecordingRec()
    sink = RerunSink(rec)  # type: ignore[arg-type]
    for k, a in enumerate([0, 1, 1, 0, 0]):
        m.on_state(safe_state(1, k, active=bool(a), feasible=k != 2))
        m.on_state(safe_state(2, k))  # never acts: never ringed
    m.on_state(safe_state(1, 5, active=True))  # acting at the end of a batch ...
    sink.write(m.take())
    for k in (6, 7):
        m.on_state(safe_state(1, k))  # ... and no longer at the start of the next
    sink.write(m.take())
    for k in (8, 9):
        m.on_state(safe_state(1, k))  # nothing new: nothing sent
    sink.write(m.take())
    assert "plane/safety/2" not in rec.sent
    (first, second) = rec.sent["plane/safety/1"]
    ticks, cols = first
    assert ticks == [1, 2, 3, 5]  # the rings, and the row at which the first stretch ended
    centres = cols["Ellipses2D:centers"]
    assert [len(c) for c in centres] == [1, 1, 0, 1]
    assert centres[0] == [[1.0, 2.0]]
    colours = [c[0] if c else None for c in cols["Ellipses2D:colors"]]
    rgba = [[(v >> s) & 0xFF for s in (24, 16, 8)] if v is not None else None for v in colours]
    assert rgba == [SAFETY_ACTIVE_RGB, SAFETY_INFEASIBLE_RGB, None, SAFETY_ACTIVE_RGB]
    assert cols["Ellipses2D:half_sizes"][0] == [pytest.approx([0.035, 0.035])]  # d_s / 2
    ticks, cols = second
    assert ticks == [6] and cols["Ellipses2D:centers"] == [[]]


def test_sink_rings_read_back_from_a_file(tmp_path: Path) -> None:
    m = FormationModel()
    m.on_reference(safe_reference())
    m.on_alive(1, True)
    for k, a in enumerate([0, 1, 1, 0]):
        m.on_state(safe_state(1, k, active=bool(a)))
    m.on_metrics(proximity(2, 0.2, (1, 2), (1,)))
    rows, _, static = written(m.take(), tmp_path / "s.rrd")
    assert rows["/plane/safety/1"] == 3 and rows["/proximity/min_distance"] == 1 and rows["/safety/active"] == 1
    assert {"/proximity/min_distance", "/proximity/safety_distance", "/safety/active"} <= static
