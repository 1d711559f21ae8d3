"""swarm's Python API without processes: load_scenario's overrides and errors, simulate's Run (its
arrays, frames, metrics, figures), the results directory round trip, the CLI calling the same
functions, a supervisor's results read back, and launch_async on a running loop (with a stand-in
launcher: the real launch is tests/api/test_launch.py's)."""

from __future__ import annotations

import asyncio
import json
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

import swarm
from swarm.cli import main
from swarm.exceptions import ConditionError, ScenarioError, SwarmError
from swarm.runtime.launch import launcher
from swarm.runtime.launch.plan import Plan
from swarm.runtime.launch.result import LaunchResult

ARRAYS = ("q", "p_d", "theta_d", "e", "theta_e", "v_applied", "omega_applied", "adjacency")


@pytest.fixture(scope="module")
def chain() -> swarm.Run:
    """thesis-4.3.1 (chain graph 1-2-3), 2 s."""
    return swarm.simulate(swarm.load_scenario("thesis-4.3.1", duration_s=2.0))


@pytest.fixture(scope="module")
def switching() -> swarm.Run:
    """The switching demo (range graph: links come and go), 4 s."""
    return swarm.simulate(swarm.load_scenario("demo-switching", duration_s=4.0))


def test_overrides_change_only_the_fields_named() -> None:
    base = swarm.load_scenario("thesis-4.3.1")
    s = swarm.load_scenario("thesis-4.3.1", duration_s=3.5, dt_s=0.001, graph="ring")
    assert (s.duration_s, s.dt_s, s.graph.kind) == (3.5, 0.001, "ring")
    assert s.replace(duration_s=base.duration_s, dt_s=base.dt_s, graph=base.graph) == base
    assert swarm.load_scenario("demo-switching", n=9).size == 9
    assert swarm.load_scenario(s, formation="other").formation == "other"  # a Scenario object as it is
    ranged = swarm.load_scenario("thesis-4.3.1", graph="range:2.5:0.1").graph
    assert (ranged.kind, ranged.radius_m, ranged.hysteresis_m) == ("range", 2.5, 0.1)  # type: ignore[union-attr]


def test_overrides_that_are_wrong_say_what_and_why_in_one_line() -> None:
    cases = {
        "duration_s=-1: duration_s: must be greater than 0": {"duration_s": -1},
        "dt_s: must be a valid number": {"dt_s": "fast"},
        "has no field durations; its fields: name,": {"durations": 3},
        "--graph 'star' is not a graph": {"graph": "star"},
        "law='no-such-law': law": {"law": "no-such-law"},
        "-n 5 is not valid for scenario 'thesis-4.3.1': it has 3 robots": {"n": 5},
    }
    for says, overrides in cases.items():
        with pytest.raises(ScenarioError) as exc:
            swarm.load_scenario("thesis-4.3.1", **overrides)
        assert says in str(exc.value) and "\n" not in str(exc.value), str(exc.value)
    with pytest.raises(ScenarioError, match="no scenario named 'thesis-9'"):
        swarm.load_scenario("thesis-9")


def test_the_frame_holds_the_arrays(chain: swarm.Run) -> None:
    states, edges = chain.to_pandas()
    steps, n = chain.t.size, chain.size
    assert (steps, n) == (1001, 3) and states.shape == (steps * n, 15)
    for i in range(n):
        mine = states[states.robot == i + 1]
        np.testing.assert_array_equal(mine.t, chain.t)
        np.testing.assert_array_equal(mine.x, chain.q[:, i, 0])
        np.testing.assert_array_equal(mine.theta, chain.q[:, i, 2])
        np.testing.assert_array_equal(mine.e_y, chain.e[:, i, 1])
        np.testing.assert_array_equal(mine.omega, chain.omega[:, i])
        np.testing.assert_array_equal(mine.v_applied, chain.v_applied[:, i])
    assert edges.to_dict("records") == [  # the chain 1-2-3 throughout
        {"i": 1, "j": 2, "t_from": 0.0, "t_to": 2.0},
        {"i": 2, "j": 3, "t_from": 0.0, "t_to": 2.0},
    ]


def test_the_edge_frames_give_back_the_graph(switching: swarm.Run) -> None:
    a = switching.adjacency
    mutual = a & a.transpose(0, 2, 1)
    intervals = switching.to_pandas().edges
    samples = switching.to_pandas(edges="samples").edges
    assert (intervals.t_to < switching.t[-1]).any() and (intervals.t_to == switching.t[-1]).any()  # links went
    rebuilt = np.zeros_like(a)
    for row in intervals.itertuples():
        k = (switching.t >= row.t_from) & (switching.t <= row.t_to)
        assert not rebuilt[k, row.i - 1, row.j - 1].any(), "intervals of one link overlap"
        rebuilt[k, row.i - 1, row.j - 1] = rebuilt[k, row.j - 1, row.i - 1] = True
    np.testing.assert_array_equal(rebuilt, mutual)
    assert len(samples) == int(mutual.sum()) // 2 and (samples.i < samples.j).all()


def test_metrics_are_the_summary_the_cli_writes(tmp_path: Path, chain: swarm.Run) -> None:
    assert main(["simulate", "thesis-4.3.1", "--duration", "2", "--out", str(tmp_path)]) == 0
    written = json.loads((tmp_path / "summary.json").read_text())
    assert written == json.loads(json.dumps(chain.summary))
    assert chain.metrics == written["metrics"] and chain.metrics["I_final"] < chain.metrics["I_peak"]
    assert chain.series["I"].shape == chain.t.shape and chain.series["I"][-1] == pytest.approx(
        written["metrics"]["I_final"], rel=1e-5
    )
    cli = swarm.load_run(tmp_path)
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(cli, name), getattr(chain, name), err_msg=name)


@pytest.mark.parametrize("which", ["chain", "switching"])
def test_save_and_load_run_give_the_same_run(tmp_path: Path, which: str, request: pytest.FixtureRequest) -> None:
    run: swarm.Run = request.getfixturevalue(which)
    again = swarm.load_run(run.save(tmp_path / "r"))
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(again, name), getattr(run, name), err_msg=name)
    np.testing.assert_allclose(again.t, run.t, rtol=0, atol=1e-9)  # trajectory.csv keeps t to 1e-9 s
    assert again.summary == json.loads(json.dumps(run.summary)) and again.scenario == run.scenario
    assert again.events == json.loads(json.dumps(run.events)) and again.present is None
    assert np.isnan(again.v).all()  # the commanded inputs are not in the results
    pd.testing.assert_frame_equal(again.to_pandas().edges, run.to_pandas().edges, check_exact=False, atol=1e-9)
    with pytest.raises(SwarmError, match="already holds a run"):
        again.save(tmp_path / "r")
    again.save(tmp_path / "r", overwrite=True)
    with pytest.raises(SwarmError, match="is not a run directory"):
        swarm.load_run(tmp_path / "nothing")


def test_plot_gives_figures(switching: swarm.Run) -> None:
    figures = switching.plot_all()
    assert list(figures) == ["paths", "tracking_errors", "coordination_errors", "index_I", "lyapunov_V", "edges"]
    for kind, fig in figures.items():
        assert isinstance(fig, Figure) and all(ax.lines for ax in fig.axes), kind
    paths = figures["paths"]
    assert len(paths.axes[-1].lines) == 2 * switching.size  # desired and actual, per robot
    np.testing.assert_array_equal(paths.axes[-1].lines[1].get_xdata(), switching.q[:, 0, 0])
    edges = figures["edges"].axes[0].lines[0].get_ydata()
    np.testing.assert_array_equal(edges, switching.adjacency.sum(axis=(1, 2)) / 2)
    with pytest.raises(ValueError, match="no figure 'map'"):
        switching.plot("map")


def test_simulate_checks_conditions_and_mode() -> None:
    s = swarm.load_scenario("thesis-4.3.1", duration_s=0.1, dt_s=0.02)  # above the sampled-data limit
    with pytest.raises(ConditionError):
        swarm.simulate(s)
    assert swarm.simulate(s, allow=["all"]).t.size == 6
    with pytest.raises(SwarmError, match="'discrete' or 'continuous'"):
        swarm.simulate(s, "lockstep")  # type: ignore[arg-type]
    continuous = swarm.simulate("thesis-4.4", "continuous", allow=["all"])
    assert continuous.mode == "continuous" and continuous.summary["scenario"] == "thesis-4.4"


def test_load_run_reads_a_supervisors_lockstep_results(tmp_path: Path) -> None:
    from tests.runtime.unit.formation_in_memory import run_in_memory

    s = swarm.load_scenario("demo-switching", duration_s=2.0)
    run_in_memory(s, tmp_path, "lockstep", [[1, 2, 3], [4, 5, 6]])
    recorded, simulated = swarm.load_run(tmp_path), swarm.simulate(s)
    assert recorded.mode == "lockstep" and recorded.outcome == "completed" and recorded.present is None
    assert float(np.abs(recorded.q - simulated.q).max()) <= 1e-9
    np.testing.assert_array_equal(recorded.adjacency, simulated.adjacency)


def _stand_in(calls: list[Plan], release: threading.Event) -> Any:
    """A launcher that waits (in the worker thread) until the event loop sets `release`, then
    writes the discrete simulation's results as the supervisor would."""

    def launch(plan: Plan, *, status: bool = True, console: Any = None) -> LaunchResult:
        calls.append(plan)
        assert release.wait(30.0), "the event loop did not run while the launch was going"
        swarm.simulate(plan.scenario).save(plan.out_dir, overwrite=True)
        return LaunchResult(0, plan.out_dir, json.loads((plan.out_dir / "summary.json").read_text()))

    return launch


def test_launch_async_leaves_the_loop_running(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[Plan] = []
    release = threading.Event()
    monkeypatch.setattr(launcher, "launch", _stand_in(calls, release))
    s = swarm.load_scenario("thesis-4.4", duration_s=0.5)  # dt 20 ms: the realtime period

    async def notebook() -> swarm.Run:
        running = asyncio.ensure_future(
            swarm.launch_async(s, "realtime", hosts=2, out=tmp_path / "o", dashboard=True, check_resources=False)
        )
        while not calls and not running.done():
            await asyncio.sleep(0.01)  # the loop goes on while the launch has started
        release.set()
        return await running

    run = asyncio.run(notebook())
    plan = calls[0]
    assert (plan.mode, plan.hosts, plan.period_s, plan.out_dir) == ("realtime", 2, 0.02, tmp_path / "o")
    assert plan.dashboard == ["--save", str(tmp_path / "o" / "dashboard.rrd")]
    assert json.loads(plan.scenario_file.read_text())["duration_s"] == 0.5
    assert run.path == tmp_path / "o" and run.launch is not None and run.launch.returncode == 0
    with pytest.raises(SwarmError, match="already holds a run"):
        swarm.launch(s, out=tmp_path / "o", check_resources=False)
    assert len(calls) == 1
