"""The thesis's simulation scenarios behave as the thesis says (issue acceptance)."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from swarm.core.metrics import max_coordination_error, tracking_norms
from swarm.exceptions import ConditionError
from swarm.results import summarise
from swarm.scenario import list_scenarios, load_scenario
from swarm.scenario.conditions import enforce
from swarm.sim import Run, simulate

from .helpers import coarser_reference, scenario, shipped_run

SCENARIOS = Path(__file__).parents[2] / "swarm" / "scenario" / "scenarios"
EXPECTED = {
    "thesis-4.3.1",
    "thesis-4.3.1-disconnected",
    "thesis-4.3.2",
    "thesis-4.3.2-disconnected",
    "thesis-4.3.3",
    "thesis-6.3",
    "thesis-6.3-disconnected",
    "thesis-6.4",
    "thesis-4.4",
}


def run_of(name: str) -> Run:
    enforce(load_scenario(name))
    return shipped_run(name)


def test_all_thesis_scenarios_ship_and_validate() -> None:
    assert set(list_scenarios()) >= EXPECTED
    for name in EXPECTED:
        enforce(load_scenario(name))


def test_4_3_1_formation_forms_and_perturbation_spreads_only_when_connected() -> None:
    connected, alone = run_of("thesis-4.3.1"), run_of("thesis-4.3.1-disconnected")
    t = connected.t
    for run in (connected, alone):
        assert tracking_norms(run.e[-1]).max() < 1e-3  # the formation forms and tracks
    after = (t > 25.0) & (t < 35.0)
    moved = {k: tracking_norms(r.e[after][:, 1:]).max() for k, r in (("conn", connected), ("alone", alone))}
    assert moved["conn"] > 0.1  # robots 2 and 3 leave their paths to keep the shape
    assert moved["alone"] < 1e-3  # uncoupled, they do not react


def test_4_3_1_coordination_errors_vanish_before_tracking_errors() -> None:
    s = load_scenario("thesis-4.3.1")
    summary = summarise(run_of("thesis-4.3.1"), s, "discrete", [])
    m = summary["metrics"]
    for track, coord in zip(m["tracking_settle"], m["coordination_settle"], strict=True):
        assert coord["settle_s"] < track["settle_s"]


def test_4_3_2_sigma_vanishes_but_not_e_when_connected() -> None:
    conn, alone = run_of("thesis-4.3.2"), run_of("thesis-4.3.2-disconnected")
    assert max_coordination_error(conn.e[-1]) < 1e-3
    assert tracking_norms(conn.e[-1]).min() > 0.5
    assert max_coordination_error(alone.e[-1]) > 1.0


def test_4_3_3_speed_within_bound_and_omega_claim_fails() -> None:
    s = load_scenario("thesis-4.3.3")
    run = run_of("thesis-4.3.3")
    assert np.abs(run.v).max() <= 2.0
    sat = summarise(run, s, "discrete", enforce(s))["saturation"]
    assert sat["4.48_holds"] is True
    assert sat["4.49_holds"] is False and sat["tight_holds"] is False
    assert sat["max_abs_omega_reached"] > 2.0  # the thesis's |omega| <= 2 does not hold


def test_4_3_3_refused_without_its_allowances() -> None:
    s = load_scenario("thesis-4.3.3").replace(allow_violations=[])
    with pytest.raises(ConditionError, match=r"\[symmetric-gains\].*C_12 = \[30.0, 160.0\] but C_21 = \[40.0"):
        enforce(s)


def test_a_scenario_within_the_tight_bound_never_exceeds_its_limits() -> None:
    """thesis-4.4 satisfies swarm's bound (not the printed (4.49)): the commanded inputs stay inside."""
    s = load_scenario("thesis-4.4")
    sat = summarise(run_of("thesis-4.4"), s, "discrete", enforce(s))["saturation"]
    assert sat["tight_holds"] and not sat["4.49_holds"]
    run = run_of("thesis-4.4")
    assert np.abs(run.v).max() <= 0.13 and np.abs(run.omega).max() <= 1.7


def test_tight_bound_is_never_looser_than_the_printed_one() -> None:
    from swarm.scenario.conditions import saturation_bounds

    for name in ("thesis-4.3.3", "thesis-4.4"):
        b = saturation_bounds(load_scenario(name))
        assert np.all(b.omega_needed_tight <= b.omega_needed_printed)


def test_leader_follower_converges_with_a_connected_graph() -> None:
    s = scenario(
        law={"name": "leader-follower"},
        gains={"c_e": [2.0, 4.0], "c_theta": 1.0, "c_sigma": [2.0, 4.0], "leader": 2},
        robots=[
            {"id": 1, "initial": [2.5, 0.5, 0.0]},
            {"id": 2, "initial": [1.5, -0.5, 1.0]},
            {"id": 3, "initial": [2.0, 1.0, 2.0]},
        ],
        duration_s=60.0,
        dt_s=0.01,
    )
    g = s.formation_gains()
    assert np.all(g.c_e[[0, 2]] == 0) and np.all(g.c_e[1] > 0)
    enforce(s)
    run = simulate(s)
    assert tracking_norms(run.e[-1]).max() < 1e-2
    with pytest.raises(ConditionError, match="connected-graph"):
        enforce(s.replace(graph={"kind": "edges", "edges": [{"between": [1, 2]}]}))


def test_pure_coordination_consensus_only_within_components() -> None:
    s = scenario(
        law={"name": "pure-coordination"},
        gains={"c_theta": 1.0, "c_sigma": [2.0, 4.0]},
        robots=[{"id": i, "initial": [2.0 * np.cos(i), 2.0 * np.sin(i), i]} for i in range(1, 5)],
        reference={
            "trajectory": {"kind": "circle", "centre": [0, 0], "radius_m": 2.0, "rate_rad_s": 0.2},
            "shape": {"kind": "constant", "offsets_m": [[0, 0], [0.3, 0], [0, 0.3], [0.3, 0.3]]},
        },
        graph={"kind": "edges", "edges": [{"between": [1, 2]}, {"between": [3, 4]}]},
        duration_s=40.0,
        dt_s=0.01,
    )
    run = simulate(s)
    e = run.e[-1]
    assert np.linalg.norm(e[0] - e[1]) < 1e-3 and np.linalg.norm(e[2] - e[3]) < 1e-3
    assert np.linalg.norm(e[0] - e[2]) > 0.1


def test_discrete_converges_to_continuous_as_dt_shrinks(monkeypatch: pytest.MonkeyPatch) -> None:
    """RMS position difference over the first 3 s of thesis-4.3.1 (its transient, where the modes
    differ most) at dt = 4, 2, 1 ms: about 0.24, 0.11, 0.056 m (ratios 0.48, 0.49)."""
    from swarm.sim.validation import mode_difference

    coarser_reference(monkeypatch)  # the gaps are centimetres
    s = load_scenario("thesis-4.3.1").replace(duration_s=3.0)
    rows = mode_difference(s, [0.004, 0.002, 0.001])
    rms = [r["rms_m"] for r in rows]
    print(f"\nthesis-4.3.1, first 3 s: RMS discrete - continuous at dt = 4, 2, 1 ms: {rms}")
    assert rms[0] > rms[1] > rms[2]
    assert rms[2] < 0.6 * rms[1]  # about first order in dt


# Commanded and applied input maxima (issue 12's fix (c); test_heading_switching_and_scenario_claims.py)


@functools.cache
def summary_4_3_3() -> dict:  # type: ignore[type-arg]
    s = load_scenario("thesis-4.3.3")
    run = shipped_run("thesis-4.3.3")
    return {"summary": summarise(run, s, "discrete", enforce(s)), "run": run}


def test_4_3_3_summary_reports_commanded_and_applied_maxima() -> None:
    """The law commands |omega| = 2.21 > omega_bar = 2; the plant applies at most 2. Both are reported."""
    got = summary_4_3_3()
    sat, m, run = got["summary"]["saturation"], got["summary"]["metrics"], got["run"]
    assert sat["max_abs_omega_applied"] <= sat["omega_bar"] == 2.0
    assert sat["max_abs_v_applied"] <= sat["v_bar"]
    assert m["max_abs_omega_applied_rad_s"] <= 2.0 and m["max_abs_v_applied_m_s"] <= 2.0
    assert sat["max_abs_omega_commanded"] > 2.2 and sat["max_abs_omega_commanded"] == m["max_abs_omega_rad_s"]
    assert sat["max_abs_omega_applied"] == pytest.approx(np.abs(run.omega_applied).max())
    assert sat["max_abs_omega_reached"] == sat["max_abs_omega_commanded"]  # schema-1 name


def test_4_3_3_scenario_and_results_say_what_the_summary_says() -> None:
    sat = summary_4_3_3()["summary"]["saturation"]
    commanded = f"{sat['max_abs_omega_commanded']:.2f}"
    comment = (SCENARIOS / "thesis-4.3.3.toml").read_text()
    assert f"commands |omega| up to {commanded} > 2" in comment and "applied |omega| stays <= 2" in comment
    results = (Path(__file__).parents[2] / "docs" / "results.md").read_text()
    assert f"`saturation.max_abs_omega_commanded` {commanded}" in results
    assert "`saturation.max_abs_omega_applied` 2)" in results
