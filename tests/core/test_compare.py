"""`swarm compare`: controllers files, gain variants, measurements, Section 6.5's findings, the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from swarm.cli import main
from swarm.exceptions import ScenarioError, SwarmError
from swarm.io.compare import (
    CONTROLLERS_DIR,
    Controllers,
    GainVariant,
    controller_scenario,
    controllers_path,
    fit_dt,
    law_known,
    load_controllers,
    measure,
    plan,
    scaled,
    windows,
)
from swarm.io.compare_report import REL_TOL, judge
from swarm.scenario import list_scenarios, load_scenario
from swarm.scenario.conditions import stability_limit
from swarm.sim import simulate

from .helpers import scenario

CHAPTER4 = ("tracking-coordination", "angular-synchronisation", "pure-coordination", "saturated")
PENDING = ("cascade-kinematic", "cascade-dynamic", "cascade-saturated", "carlike-backstepping")
ST, SC = GainVariant("strong-tracking", 4.0, 1.0), GainVariant("strong-coupling", 1.0, 4.0)


@pytest.mark.parametrize("name", ["thesis-6.2", "thesis-6.3", "thesis-6.4"])
def test_controllers_files_validate_and_drafts_wait_for_their_wiring(name: str) -> None:
    ctl = load_controllers(controllers_path(name))
    assert set(CHAPTER4) | set(PENDING) <= set(ctl.entries)
    drafts = {n for n, e in ctl.entries.items() if e.get("draft")}
    assert drafts <= set(PENDING)  # Chapters 3, 5: drafts until their wiring lands
    assert {v.name for v in ctl.variants} == {"strong-tracking", "strong-coupling"}
    if name not in list_scenarios():  # thesis-6.2 until the catalogue has it
        return
    base = load_scenario(name)
    p = plan(base, ctl, None, ["nominal"])  # every entry but the drafts validates, conditions included
    assert {entry for entry, _, _ in p.jobs} == set(ctl.entries) - drafts
    assert all(any(line.startswith(f"{d}: a draft entry") for line in p.skipped) for d in drafts)
    for entry in drafts:  # named, a draft runs once it validates, else is skipped with the reason
        named = plan(base, ctl, [entry, "tracking-coordination"], ["nominal"])
        ran = entry in {e for e, _, _ in named.jobs}
        reason = next((line for line in named.skipped if line.startswith(f"{entry}: ")), "")
        assert ran != bool(reason)
        if not law_known(entry):
            assert "not known to this swarm's LawConfig" in reason
        elif not ran:
            assert "does not validate yet" in reason and "\n" not in reason


def test_controllers_are_package_data_next_to_the_scenarios() -> None:
    scenario_package = Path(load_scenario.__code__.co_filename).parent
    assert scenario_package / "controllers" == CONTROLLERS_DIR
    assert sorted(p.stem for p in CONTROLLERS_DIR.glob("*.toml")) == ["thesis-6.2", "thesis-6.3", "thesis-6.4"]


def test_overrides_merge_and_replace_the_law() -> None:
    base = load_scenario("thesis-4.4")  # saturated, alpha = 0.05 tanh
    same = controller_scenario(base, "saturated", {"gains": {"c_sigma": [1.0, 2.0]}}, "t")
    assert same.law == base.law and same.gains.c_sigma == (1.0, 2.0) and same.gains.c_e == base.gains.c_e
    other = controller_scenario(base, "tracking-coordination", {}, "t")  # alpha, beta do not leak in
    assert other.law.name == "tracking-coordination" and other.law.alpha is None
    cross = load_scenario("thesis-6.4")  # an edge list: another graph kind replaces it, edges and all
    assert controller_scenario(cross, "tracking-coordination", {"graph": {"kind": "ring"}}, "t").graph.kind == "ring"
    renamed = controller_scenario(base, "my-entry", {"law": {"name": "pure-coordination"}}, "t")
    assert renamed.law.name == "pure-coordination"
    with pytest.raises(ScenarioError) as err:
        controller_scenario(base, "tracking-coordination", {"gains": {"c_theta": "x"}}, "file.toml")
    assert "\n" not in str(err.value) and str(err.value).startswith("file.toml [tracking-coordination]: invalid")


def test_variants_scale_every_gain_of_their_kind_and_fit_dt() -> None:
    own = {"between": [1, 2], "c_sigma": [1.0, 2.0], "c_theta": 0.5}
    edges = {"kind": "edges", "edges": [own, {"between": [2, 3]}]}
    s = scenario(graph=edges, gains={"c_e": [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]], "c_sigma": [1.0, 2.0]})
    t = scaled(s, GainVariant("t", 3.0, 1.0), "x")
    assert t.gains.c_e == [(3.0, 6.0), (9.0, 12.0), (15.0, 18.0)] and t.gains.c_sigma == (1.0, 2.0)
    c = scaled(s, GainVariant("c", 1.0, 2.0), "x")
    assert c.gains.c_sigma == (2.0, 4.0) and c.graph.edges[0].c_sigma == (2.0, 4.0)  # type: ignore[union-attr]
    assert c.graph.edges[0].c_theta == 1.0 and c.gains.c_e == s.gains.c_e  # type: ignore[union-attr]
    base = load_scenario("thesis-6.4")  # dt 1 ms, limit 1.18 ms
    assert fit_dt(base) == (base, None)
    strong, note = fit_dt(scaled(base, SC, "x"))
    k = base.dt_s / strong.dt_s
    assert note and k == round(k) and strong.dt_s < 0.9 * stability_limit(strong).dt_max_s


def test_windows_default_to_the_perturbations() -> None:
    s = load_scenario("thesis-6.3")
    assert windows(None, s) == [(0.0, 30.0), (30.0, 90.0)]
    assert windows([0.0, 27.0, 200.0], s) == [(0.0, 27.0), (27.0, 90.0)]
    assert windows(None, scenario()) == [(0.0, 5.0 / 3), (5.0 / 3, 5.0)]


def _numbers(track: float, coord: float, exc: float | None, tracks: bool = True) -> dict[str, object]:
    return {"tracking_rms_m": track, "coordination_rms_m": coord, "excursion_m": exc, "tracks": tracks}


def test_findings_follow_the_numbers() -> None:
    # A case where every finding must be supported: each variant moves its numbers the stated way.
    agree = {
        ("a", "nominal"): _numbers(0.10, 0.05, 0.02),
        ("a", "strong-tracking"): _numbers(0.05, 0.05, 0.01),
        ("a", "strong-coupling"): _numbers(0.12, 0.02, 0.04),
        ("p", "nominal"): _numbers(0.3, 0.05, 0.2, tracks=False),
        ("p", "strong-coupling"): _numbers(0.9, 0.01, 0.1, tracks=False),  # pure: judged on shape only
    }
    found = {c["finding"]: c for c in judge(agree, [ST, SC])}
    assert all(c["verdict"] == "supported" for c in found.values())
    assert found["coupling-shape"]["judged"] == 2 and found["coupling-excursion"]["judged"] == 1
    assert found["tracking-error"]["evidence"][0] == {
        "entry": "a", "nominal": 0.10, "variant": 0.05, "change": -0.5, "holds": True,
    }  # fmt: skip
    # The same numbers the other way round: not supported; a change inside REL_TOL does not count.
    disagree = dict(agree)
    disagree[("a", "strong-tracking")] = _numbers(0.10 * (1 - REL_TOL / 2), 0.05, 0.03)
    disagree[("p", "strong-coupling")] = _numbers(0.9, 0.06, 0.1, tracks=False)
    found = {c["finding"]: c for c in judge(disagree, [ST, SC])}
    assert found["tracking-error"]["verdict"] == "not supported"
    assert found["tracking-excursion"]["verdict"] == "not supported"
    assert (found["coupling-shape"]["verdict"], found["coupling-shape"]["held"]) == ("not supported", 1)
    # Without a perturbation there is no excursion; without the variant nothing is judged.
    calm = {k: {**v, "excursion_m": None} for k, v in agree.items()}
    assert {c["finding"]: c["verdict"] for c in judge(calm, [ST, SC])}["coupling-excursion"] == "not judged"
    assert {c["verdict"] for c in judge(agree, [])} == {"not judged"}


def test_measure_integrates_the_held_inputs() -> None:
    s = scenario(duration_s=2.0, perturbations=[{"t_s": 1.0, "agent": 2, "dx_m": 0.2, "dy_m": 0.0}])
    run = simulate(s)
    m = measure(run, s, "tracking-coordination", "nominal").numbers
    dt = s.dt_s
    assert m["effort_v"] == pytest.approx(float(np.sum(run.v_applied[:-1] ** 2) * dt), rel=1e-5)
    assert m["effort"] == pytest.approx(m["effort_v"] + m["effort_omega"], rel=1e-5)
    e = np.linalg.norm(run.e, axis=-1)
    assert m["tracking_rms_m"] == pytest.approx(float(np.sqrt(np.mean(e**2))), rel=1e-5)
    assert m["excursion_m"] is not None and m["excursion_m"] >= 0
    assert [p["from_s"] for p in m["tracking_settle"]] == [0.0, 1.0]


def test_a_lockstep_results_directory_reads_back_as_the_run(tmp_path: Path) -> None:
    from swarm.cli.compare import run_from_results
    from swarm.results import summarise, write_results

    s = scenario(duration_s=1.0, perturbations=[{"t_s": 0.5, "agent": 1, "dx_m": 0.1, "dy_m": 0.0}])
    run = simulate(s)
    write_results(run, s, summarise(run, s, "discrete", []), tmp_path)
    a = measure(run, s, "x", "nominal").numbers
    b = measure(run_from_results(tmp_path, s), s, "x", "nominal").numbers
    assert a.keys() == b.keys()
    for k in ("tracking_rms_m", "coordination_rms_m", "I_mean", "excursion_m", "effort"):
        assert b[k] == pytest.approx(a[k], rel=1e-6), k


def test_compare_thesis_6_3_writes_the_report_and_decides_from_its_numbers(tmp_path: Path) -> None:
    out = tmp_path / "cmp"
    laws = "tracking-coordination,pure-coordination"
    assert main(["compare", "thesis-6.3", "--laws", laws, "--duration", "32", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    figures = {"paths-tracking-coordination.png", "paths-pure-coordination.png", "index_I.png", "errors.png"}
    assert figures | {"summary.png", "compare.md", "compare.json"} <= names
    md = (out / "compare.md").read_text()
    assert "| law | variant | dt [ms] | RMS ‖e‖ [m] |" in md and "## Section 6.5's findings" in md
    data = json.loads((out / "compare.json").read_text())
    runs = {(r["law"], r["variant"]): r for r in data["runs"]}
    assert set(runs) == {("tracking-coordination", v) for v in ("nominal", "strong-tracking", "strong-coupling")} | {
        ("pure-coordination", "nominal"),
        ("pure-coordination", "strong-coupling"),
    }
    for key in runs:
        assert f"| {key[0]} | {key[1]} |" in md
    assert runs[("tracking-coordination", "strong-coupling")]["dt_s"] == pytest.approx(0.001)  # limit 1.45 ms
    found = {c["finding"]: c for c in data["findings"]}
    for c in found.values():  # the verdicts are the numbers' verdicts
        assert c == next(x for x in judge(runs, [ST, SC]) if x["finding"] == c["finding"])
        for e in c["evidence"]:
            assert e["nominal"] == runs[(e["entry"], "nominal")][c["metric"]]
    # The measured case the thesis describes: 4x coupling keeps the shape (both laws), 4x tracking
    # tracks the paths; by clear margins here, so these must come out supported.
    shape = found["coupling-shape"]
    assert (shape["verdict"], shape["judged"]) == ("supported", 2)
    assert all(e["change"] < -0.2 for e in shape["evidence"])
    assert found["tracking-error"]["verdict"] == "supported" and found["tracking-error"]["judged"] == 1
    assert f"**{shape['verdict']}** (2 of 2 laws)" in md


def test_compare_refuses_bad_input_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = str(tmp_path / "x")
    for argv in (
        ["compare", "thesis-6.3", "--laws", "no-such-entry", "--out", out],
        ["compare", "thesis-6.3", "--windows", "5,2", "--out", out],
        ["compare", "thesis-4.4", "--out", out],  # no controllers file
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("swarm: ") and err.count("\n") == 1, err
    if "thesis-6.2" not in list_scenarios():
        assert main(["compare", "thesis-6.2", "--out", out]) == 2
        assert "not in this swarm's catalogue yet" in capsys.readouterr().err
    with pytest.raises(SystemExit) as ex:
        main(["compare", "thesis-6.3", "--mode", "realtime"])
    assert ex.value.code == 2
    with pytest.raises(SwarmError, match="nothing to compare: no-such-law-yet: law 'no-such-law-yet' is not known"):
        plan(load_scenario("thesis-6.3"), Controllers("t.toml", {"no-such-law-yet": {}}), None, None)


def test_law_option_takes_the_controllers_entry_of_the_chapter_6_scenarios(tmp_path: Path) -> None:
    """`--law X` on thesis-6.2/6.3/6.4 (and their -disconnected variants) runs X with the parameters
    `swarm compare` uses for it (Section 6.2's gains, plant, saturations); elsewhere it renames the law."""
    from swarm.settings import with_controller

    car = with_controller(load_scenario("thesis-6.2-disconnected"), "carlike-backstepping")
    assert car.law.name == "carlike-backstepping" and car.plant.kind == "carlike"
    assert car.graph == load_scenario("thesis-6.2-disconnected").graph  # the base scenario's graph
    assert with_controller(load_scenario("thesis-4.3.1"), "saturated") == load_scenario("thesis-4.3.1")
    out = tmp_path / "dyn"
    assert main(["simulate", "thesis-6.3", "--law", "cascade-dynamic", "--duration", "1", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["law"], summary["plant"]) == ("cascade-dynamic", "dynamic-unicycle")
