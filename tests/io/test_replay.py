"""`swarm replay` of a simulated and of a launched run: the .rrd read back with Rerun's own reader
(rerun.chunk.RrdReader) against the run's samples; the links timeline; figure formats; the
docs/replay.md snippet."""

from __future__ import annotations

import collections
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarm.cli import main as swarm_main
from swarm.io.dashboard.blueprint import LINK_HIGH, link_row
from swarm.io.links import adjacency_from_events, link_history
from swarm.io.plots import FIGURE_FORMATS, plot_links, plot_run, save_figure
from swarm.io.replay import replay, stream_simulation
from swarm.results import read_trajectory_csv
from swarm.scenario import load_scenario
from swarm.sim import simulate
from tests.runtime.unit.formation_in_memory import run_in_memory

ROOT = Path(__file__).resolve().parents[2]


class Read:
    """An .rrd as Rerun reads it: rows per entity on the mission timeline, their times and values."""

    def __init__(self, path: Path) -> None:
        import rerun.chunk as rc

        reader = rc.RrdReader(path)
        (store,) = reader.recordings()
        self.blueprints = len(reader.blueprints())
        self.rows: collections.Counter[str] = collections.Counter()
        self.timelines: dict[str, set[str]] = collections.defaultdict(set)
        self.times: dict[str, list[float]] = collections.defaultdict(list)
        self.scalars: dict[str, list[float]] = collections.defaultdict(list)
        self.texts: list[str] = []
        for chunk in reader.stream(store=store):
            if "mission_time" not in chunk.timeline_names:
                continue
            e = chunk.entity_path
            self.rows[e] += chunk.num_rows
            self.timelines[e] |= set(chunk.timeline_names)
            batch = chunk.to_record_batch()
            self.times[e] += (batch.column("mission_time").cast("int64").to_numpy(zero_copy_only=False) / 1e9).tolist()
            if "Scalars:scalars" in batch.schema.names:
                self.scalars[e] += [
                    x[0] if isinstance(x, list) else x for x in batch.column("Scalars:scalars").to_pylist()
                ]
            if e == "/events":
                for x in batch.column("TextLog:text").to_pylist():
                    self.texts += [str(v) for v in x] if isinstance(x, list) else [str(x)]

    def series(self, entity: str) -> tuple[np.ndarray, np.ndarray]:
        order = np.argsort(self.times[entity], kind="stable")
        return np.asarray(self.times[entity])[order], np.asarray(self.scalars[entity])[order]


def events_of(run_dir: Path) -> list[dict[str, Any]]:
    return [json.loads(x) for x in (run_dir / "events.jsonl").read_text().splitlines() if x.strip()]


def check_against_run(run_dir: Path, rrd: Path, logged: Any | None = None) -> Read:
    """Every robot sample of trajectory.csv is a row of its robot's entities, with its values; the
    formation's series have a row per sample time; the events are the run's; the replay's own
    count is the reader's."""
    got = Read(rrd)
    cols = read_trajectory_csv(run_dir / "trajectory.csv")
    per_robot = collections.Counter(cols["agent"].tolist())
    times = np.unique(cols["t"])
    assert got.blueprints == 1
    for i, count in per_robot.items():
        for entity in ("plane/robots", "plane/trails/actual", "plane/trails/desired", "errors/e_x", "errors/e_y"):
            assert got.rows[f"/{entity}/{i}"] == count, (entity, i)
        t, e_x = got.series(f"/errors/e_x/{i}")
        mine = cols["agent"] == i
        np.testing.assert_allclose(t, cols["t"][mine], atol=1e-9)
        np.testing.assert_allclose(e_x, cols["e_x"][mine], rtol=1e-12, atol=1e-12)
    for entity in ("/coordination/sigma_max", "/plane/centre", "/metrics/I", "/metrics/V", "/metrics/components"):
        assert got.rows[entity] == times.size, entity
    recorded = [e for e in events_of(run_dir) if e["kind"] != "ready"]
    assert got.rows["/events"] == len(recorded)
    heads = sorted(t.split("]")[0] + "]" for t in got.texts)  # "edge-added [1, 2]", "perturbation [1]", ...
    assert heads == sorted(f"{e['kind']} {list(e.get('agents', []))}" for e in recorded)
    if logged is not None:
        assert logged.samples == len(cols["t"]) and logged.robots == len(per_robot)
        assert dict(got.rows) == logged.rows
    return got


def check_links(got: Read, run_dir: Path, n: int, pairs: set[tuple[int, int]]) -> None:
    """The links view has a line for each pair ever linked, raised exactly while linked."""
    drawn = {tuple(int(x) for x in e.removeprefix("/links/").split("-")) for e in got.rows if e.startswith("/links/")}
    assert drawn == pairs
    a, b = min(pairs)
    t, values = got.series(f"/links/{a}-{b}")
    assert set(np.round(values, 9)) <= {link_row(a, b, n), link_row(a, b, n) + LINK_HIGH}
    assert got.rows["/plane/graph"] == got.rows["/metrics/edges"] == t.size


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sim") / "run"
    assert swarm_main(["simulate", "demo-switching", "--duration", "12", "--out", str(out)]) == 0
    return out


def test_replay_of_a_simulated_run_writes_every_sample(simulated: Path, tmp_path: Path) -> None:
    rrd = tmp_path / "sim.rrd"
    logged = replay(simulated, save=rrd, spawn=False)
    got = check_against_run(simulated, rrd, logged)
    assert got.timelines["/plane/robots/1"] == {"mission_time"}  # not lockstep: no tick timeline
    events = events_of(simulated)
    pairs = {tuple(e["agents"]) for e in events if e["kind"] == "edge-added"}
    check_links(got, simulated, 6, pairs)
    n_t = got.rows["/metrics/I"]
    adj = adjacency_from_events(np.unique(read_trajectory_csv(simulated / "trajectory.csv")["t"]), 6, events)
    _, edges = got.series("/metrics/edges")
    assert edges.max() == adj.sum(axis=(1, 2)).max() / 2 and n_t == adj.shape[0]


def test_replay_of_a_recording_with_missing_samples(simulated: Path, tmp_path: Path) -> None:
    """Robot 2 recorded nothing after t = 5 s (as a robot that left): its entities end there."""
    import shutil

    sparse = tmp_path / "sparse"
    shutil.copytree(simulated, sparse)
    lines = (sparse / "trajectory.csv").read_text().splitlines()
    kept = [lines[0]] + [x for x in lines[1:] if not (x.split(",")[1] == "2" and float(x.split(",")[0]) > 5.0)]
    (sparse / "trajectory.csv").write_text("\n".join(kept) + "\n")
    logged = replay(sparse, save=tmp_path / "sparse.rrd", spawn=False)
    got = check_against_run(sparse, tmp_path / "sparse.rrd", logged)
    assert max(got.times["/plane/robots/2"]) == pytest.approx(5.0) and got.rows["/plane/robots/2"] == 251


def test_gaps_are_filled_as_the_results_reader_fills_them() -> None:
    from swarm.core.run import forward_fill
    from swarm.io.recorded import _filled

    rng = np.random.default_rng(3)
    for _ in range(100):
        a = rng.normal(size=(9, 4))
        a[rng.random(a.shape) < 0.5] = np.nan
        np.testing.assert_array_equal(_filled(a), forward_fill(a))


def test_swarm_replay_command_of_a_launched_lockstep_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A lockstep run of the in-memory formation writes the results directory `swarm launch` does."""
    s = load_scenario("demo-switching").replace(duration_s=2.0)
    summary, _ = run_in_memory(s, tmp_path / "run", "lockstep")
    assert summary["runtime"]["stopped"] == "completed"
    rrd = tmp_path / "ls.rrd"
    assert swarm_main(["replay", str(tmp_path / "run"), "--save", str(rrd)]) == 0
    assert f"written to {rrd}" in capsys.readouterr().out
    logged = replay(tmp_path / "run", save=tmp_path / "again.rrd", spawn=False)
    got = check_against_run(tmp_path / "run", rrd, logged)
    assert got.timelines["/plane/robots/1"] == {"mission_time", "tick"}
    listed: dict[tuple[float, int], set[int]] = {}
    for line in (tmp_path / "run" / "neighbours.csv").read_text().splitlines()[1:]:
        t, agent, nbrs, _ = line.split(",")
        listed[(float(t), int(agent))] = {int(x) for x in nbrs.split()}
    mutual = {(a, b) for (t, a), nb in listed.items() for b in nb if a < b and a in listed.get((t, b), set())}
    check_links(got, tmp_path / "run", 6, mutual)


@pytest.mark.process
def test_swarm_replay_of_a_real_launch(tmp_path: Path) -> None:
    """`swarm launch` (supervisor and a process per robot over Zenoh), then `swarm replay --save`."""
    from tests.runtime.harness import run_swarm

    out, rrd = tmp_path / "run", tmp_path / "launch.rrd"
    launched = run_swarm(
        "launch", "thesis-4.3.1", "--mode", "lockstep", "--duration", "0.5", "--out", str(out), "--quiet"
    )
    assert launched.returncode == 0, launched.stdout + launched.stderr
    replayed = run_swarm("replay", str(out), "--save", str(rrd))
    assert replayed.returncode == 0, replayed.stderr
    assert "3 robots, 753 robot samples over 0.5 s" in replayed.stdout
    got = check_against_run(out, rrd)
    assert got.timelines["/plane/robots/1"] == {"mission_time", "tick"}
    check_links(got, out, 3, {(1, 2), (2, 3)})  # the chain graph


def test_replay_refuses_what_is_not_a_run_and_a_viewer_without_display(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    assert swarm_main(["replay", str(tmp_path / "nowhere"), "--save", str(tmp_path / "x.rrd")]) == 2
    assert "is not a run directory (no trajectory.csv, scenario.json)" in capsys.readouterr().err
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    s = load_scenario("thesis-4.3.1").replace(duration_s=0.1)
    with pytest.raises(Exception, match="needs a display"):
        stream_simulation(simulate(s), s)


def test_stream_simulation_logs_the_simulation(tmp_path: Path) -> None:
    s = load_scenario("thesis-4.3.1").replace(duration_s=1.0)
    run = simulate(s)
    stream_simulation(run, s, save=tmp_path / "live.rrd", spawn=False)
    got = Read(tmp_path / "live.rrd")
    for i in (1, 2, 3):
        assert got.rows[f"/plane/robots/{i}"] == run.t.size
        np.testing.assert_allclose(got.series(f"/errors/e_y/{i}")[1], run.e[:, i - 1, 1])
    _, index = got.series("/metrics/I")
    assert index.size == run.t.size and index[-1] < index[0]  # the formation closes


def test_a_large_formation_is_replayed_summarised(tmp_path: Path) -> None:
    """Past PER_ROBOT_MAX robots: one trail entity for all robots, a summary per WINDOW_S, as live."""
    from swarm.io.dashboard.model import PER_ROBOT_MAX
    from swarm.io.replay import WINDOW_S
    from swarm.scenario.demo import lattice_demo

    s = lattice_demo(64).replace(duration_s=3.0)
    assert s.size > PER_ROBOT_MAX
    run = simulate(s)
    stream_simulation(run, s, save=tmp_path / "large.rrd", spawn=False)
    got = Read(tmp_path / "large.rrd")
    assert got.rows["/plane/trails/actual"] == got.rows["/metrics/I"] == run.t.size
    assert got.rows["/plane/robots"] == got.rows["/errors/norm/max"] == round(3.0 / WINDOW_S)
    assert not any(e.startswith(("/plane/robots/", "/errors/e_x/", "/links/")) for e in got.rows)


def test_link_history_spans_of_a_known_graph() -> None:
    t = np.arange(6, dtype=np.float64) * 0.5
    adj = np.zeros((6, 3, 3), dtype=bool)
    adj[0:4, 0, 1] = adj[0:4, 1, 0] = True  # 1-2 over [0, 2)
    adj[2:, 1, 2] = adj[2:, 2, 1] = True  # 2-3 from 1 s to the end
    adj[5, 0, 2] = True  # listed by robot 1 only: not a link
    h = link_history(t, adj)
    assert [(s.a, s.b, s.start_s, s.end_s) for s in h.spans()] == [(1, 2, 0.0, 2.0), (2, 3, 1.0, 2.5)]
    assert h.counts(6).tolist() == [1, 1, 2, 2, 1, 1] and h.pairs() == [(1, 2), (2, 3)]


@pytest.mark.parametrize("fmt", FIGURE_FORMATS)
def test_figures_in_every_format(tmp_path: Path, fmt: str) -> None:
    import matplotlib.pyplot as plt

    magic = {"png": b"\x89PNG", "svg": b"<?xml", "pdf": b"%PDF"}[fmt]
    s = load_scenario("demo-switching").replace(duration_s=4.0)
    run = simulate(s)
    written = plot_run(
        tmp_path, run.t, run.q, run.p_d, run.e, {"edges": run.adjacency.sum(axis=(1, 2)) / 2}, [0.0], fmt=fmt
    )
    written += plot_links(tmp_path, run.t, run.adjacency, fmt=fmt, dpi=72)
    assert {p.name for p in written} == {
        f"{n}.{fmt}" for n in ("paths", "tracking_errors", "coordination_errors", "edges", "links")
    }
    for p in written:
        assert p.read_bytes().startswith(magic), p
    fig = plt.figure()
    with pytest.raises(ValueError, match="not one of png, svg, pdf"):
        save_figure(fig, tmp_path / "x", "jpeg")
    plt.close(fig)


def test_dpi_scales_a_png(tmp_path: Path) -> None:
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    sizes = []
    for dpi in (50, 100):
        fig = plt.figure(figsize=(4, 3))
        sizes.append(mpimg.imread(save_figure(fig, tmp_path / f"f{dpi}", "png", dpi)).shape[:2])
    assert sizes == [(150, 200), (300, 400)]


def test_docs_replay_snippet_runs_and_prints_what_it_says(capsys: pytest.CaptureFixture[str]) -> None:
    text = (ROOT / "docs" / "replay.md").read_text()
    (code,) = re.findall(r"```python\n(.*?)```", text, re.S)
    exec(compile(code, "docs/replay.md", "exec"), {})
    said = re.search(r"print\(.*\)\s+#\s*(.+)", code)
    assert said is not None and capsys.readouterr().out.strip() == said.group(1).strip()
