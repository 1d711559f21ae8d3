"""The offline commands' rough edges: `simulate -n`, the one --out rule, `compare-run` of a
directory that is not a run, `report` in plain words into its own folder, --format and --dpi,
`simulate --save-rrd` / `--dashboard`."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

from swarm.cli import main
from swarm.results import read_trajectory_csv


def one_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_simulate_n_resizes_a_generated_demo(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "n4"
    assert main(["simulate", "demo-switching", "-n", "4", "--duration", "1", "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["robots"] == 4
    assert set(read_trajectory_csv(out / "trajectory.csv")["agent"]) == {1, 2, 3, 4}
    err = one_line(capsys, ["simulate", "thesis-4.4", "-n", "3", "--out", str(tmp_path / "x")])
    assert "-n 3 is not valid for scenario 'thesis-4.4': it has 4 robots" in err
    assert not (tmp_path / "x").exists()


def test_simulate_without_out_writes_runs_scenario_mode_and_says_when_it_replaces(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "thesis-4.3.1", "--duration", "1"]) == 0
    said = capsys.readouterr().out
    assert "results written to runs/thesis-4.3.1-discrete/" in said and "replacing" not in said
    assert (tmp_path / "runs" / "thesis-4.3.1-discrete" / "summary.json").exists()
    assert main(["simulate", "thesis-4.3.1", "--duration", "1"]) == 0
    said = capsys.readouterr().out
    assert "swarm simulate: replacing the earlier run in runs/thesis-4.3.1-discrete/ (--out keeps runs apart)" in said
    assert main(["simulate", "thesis-4.3.1", "--duration", "1", "--mode", "continuous"]) == 0
    assert (tmp_path / "runs" / "thesis-4.3.1-continuous" / "summary.json").exists()
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["thesis-4.3.1-continuous", "thesis-4.3.1-discrete"]


def test_every_command_s_out_help_states_the_one_rule() -> None:
    from swarm.cli.flags import OUT_RULE, default_out

    assert default_out("thesis-4.4", "realtime") == Path("runs/thesis-4.4-realtime")
    import argparse

    from swarm.cli import build_parser

    [sub] = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    helps = {name: {a.dest: a.help or "" for a in sp._actions} for name, sp in sub.choices.items()}
    for name in ("simulate", "launch", "supervisor"):
        assert f"default {OUT_RULE}" in helps[name]["out"], name
    assert "default runs/<scenario>-compare" in helps["compare"]["out"]
    assert "default RUN_DIR/report" in helps["report"]["out"]


@pytest.mark.parametrize(
    "argv", [["compare-run", "{d}/nowhere"], ["report", "{d}/nowhere"], ["recover", "{d}/nowhere"]]
)
def test_a_missing_run_directory_is_one_line_not_a_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str]
) -> None:
    argv = [a.format(d=tmp_path) for a in argv]
    err = one_line(capsys, argv)
    assert err.startswith(f"swarm: {tmp_path}/nowhere is not a run directory: it does not exist"), err


def test_compare_run_of_a_directory_without_results_names_what_is_missing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "summary.json").write_text("{}")
    err = one_line(capsys, ["compare-run", str(tmp_path)])
    assert f"swarm: {tmp_path} is not a run directory: trajectory.csv, scenario.json missing" in err, err


@pytest.fixture(scope="module")
def plotted(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """thesis-4.4 for 16 s (its perturbation is at 15 s), with --plot."""
    out = tmp_path_factory.mktemp("plotted")
    assert main(["simulate", "thesis-4.4", "--duration", "16", "--out", str(out), "--force", "--plot"]) == 0
    return out


FIGURES = ("paths", "tracking_errors", "coordination_errors", "index_I", "lyapunov_V", "edges", "links")


def test_report_writes_into_its_own_folder_and_leaves_the_plot_s_figures(
    plotted: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before = {f: (plotted / f"{f}.png").read_bytes() for f in FIGURES}
    assert main(["report", str(plotted)]) == 0
    said = capsys.readouterr().out
    assert said == f"swarm report: {plotted}/report/report.md and 7 figures (*.png) in {plotted}/report/\n"
    assert {f: (plotted / f"{f}.png").read_bytes() for f in FIGURES} == before
    for f in FIGURES:
        assert (plotted / "report" / f"{f}.png").stat().st_size > 1000, f
    md = (plotted / "report" / "report.md").read_text()
    assert "![paths](paths.png)" in md and "![links](links.png)" in md


def words_of(md: str) -> str:
    return md.split("## Figures")[0]


def assert_plain_words(text: str) -> None:
    for repr_like in ("None", "none s", "True", "False", "{", "}", "'", "[{", "from_s", "settle_s"):
        assert repr_like not in text, (repr_like, text)
    assert not re.search(r"\.0*[1-9]\d{5,}", text), text  # no float reprs (0.14301600000000001, 0.837298)


def test_report_says_it_in_words_and_numbers(plotted: Path, tmp_path: Path) -> None:
    assert main(["report", str(plotted), "--out", str(tmp_path / "r")]) == 0
    text = words_of((tmp_path / "r" / "report.md").read_text())
    assert_plain_words(text)
    assert "- perturbations at t = 15 s" in text
    assert "- law saturated, mode discrete, dt 20 ms, duration 16 s, 4 robots" in text
    assert "- graph: all-to-all" in text
    assert "| tracking settle | from 0 s: never; from 15 s: never (within 0.005 m) |" in text
    assert "Saturation bounds: (4.48) holds, (4.49) does not hold, tight holds." in text


def test_report_of_a_run_without_perturbation_and_of_a_launched_run(tmp_path: Path) -> None:
    from swarm.io.report import markdown
    from swarm.io.words import graph_words, perturbations, runtime_words, settle

    out = tmp_path / "calm"
    assert main(["simulate", "thesis-4.3.1", "--duration", "2", "--out", str(out)]) == 0
    assert main(["report", str(out)]) == 0
    text = words_of((out / "report" / "report.md").read_text())
    assert_plain_words(text)
    assert "- no perturbations" in text and "perturbations at" not in text
    assert perturbations([5.0, 15.0, 30.0]) == "perturbations at t = 5 s, 15 s and 30 s"
    assert settle([{"from_s": 0.0, "settle_s": 12.34}], None) == "from 0 s: 12.34 s"
    assert graph_words({"kind": "range", "radius_m": 0.9, "hysteresis_m": 0.1, "cell_m": None}) == (
        "range 0.9 m (hysteresis 0.1 m)"
    )
    assert graph_words({"kind": "edges", "edges": [{"between": [1, 2]}, {"between": [2, 3]}]}) == "2 edges: 1-2, 2-3"
    rt = {"stopped": "aborted", "reason": "supervisor died", "ticks_recorded": 150, "samples_missing": None}
    assert runtime_words(rt) == "Runtime: stopped aborted (supervisor died), 150 ticks recorded."
    from swarm.scenario import load_scenario

    bare = markdown({"metrics": {"I_peak": None}}, load_scenario("thesis-4.4"), 4, [], [])
    assert_plain_words(bare)  # a summary without numbers: dashes, not None


@pytest.mark.parametrize(("fmt", "magic"), [("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_report_and_plot_write_the_format_asked(plotted: Path, tmp_path: Path, fmt: str, magic: bytes) -> None:
    assert main(["report", str(plotted), "--out", str(tmp_path / fmt), "--format", fmt]) == 0
    written = sorted(p.name for p in (tmp_path / fmt).iterdir())
    assert written == sorted([*(f"{f}.{fmt}" for f in FIGURES), "report.md"])
    assert all((tmp_path / fmt / f"{f}.{fmt}").read_bytes().startswith(magic) for f in FIGURES)
    assert f"![paths](paths.{fmt})" in (tmp_path / fmt / "report.md").read_text()
    out = tmp_path / f"sim-{fmt}"
    argv = ["simulate", "thesis-4.3.1", "--duration", "1", "--out", str(out), "--plot", "--format", fmt]
    assert main(argv) == 0
    assert {p.suffix for p in out.iterdir() if p.stem in FIGURES} == {f".{fmt}"}


def test_dpi_sets_the_figures_resolution(plotted: Path, tmp_path: Path) -> None:
    assert main(["report", str(plotted), "--out", str(tmp_path / "lo"), "--dpi", "55"]) == 0
    assert main(["report", str(plotted), "--out", str(tmp_path / "hi"), "--dpi", "220"]) == 0
    lo, hi = png_size(tmp_path / "lo" / "paths.png"), png_size(tmp_path / "hi" / "paths.png")
    default = png_size(plotted / "paths.png")  # 110 dpi
    assert hi[0] == pytest.approx(4 * lo[0], abs=4) and default[0] == pytest.approx(2 * lo[0], abs=4)


def test_simulate_save_rrd_and_dashboard_stream_the_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import swarm.io.replay as replay

    calls: list[dict[str, Any]] = []

    def fake(run: Any, scenario: Any, *, save: Path | None = None, spawn: bool = True, mode: str = "") -> None:
        calls.append({"robots": run.q.shape[1], "name": scenario.name, "save": save, "spawn": spawn, "mode": mode})

    monkeypatch.setattr(replay, "stream_simulation", fake)
    rrd = tmp_path / "rec" / "run.rrd"
    argv = ["simulate", "thesis-4.4", "--duration", "1", "--out", str(tmp_path / "o"), "--save-rrd", str(rrd)]
    assert main(argv) == 0
    assert calls == [{"robots": 4, "name": "thesis-4.4", "save": rrd, "spawn": False, "mode": "discrete"}]
    assert f"dashboard: recorded to {rrd}" in capsys.readouterr().out
    assert main(["simulate", "thesis-4.4", "--duration", "1", "--out", str(tmp_path / "p"), "--dashboard"]) == 0
    assert calls[1]["spawn"] is True and calls[1]["save"] is None
    err = one_line(capsys, [*argv[:-1], str(tmp_path / "run.txt"), "--force"])
    assert "--save-rrd" in err and ".rrd" in err and len(calls) == 2


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (
            ["thesis-4.4", "--duration", "16"],
            [
                "  tracking settle          from 0 s: never; from 15 s: never (within 0.005 m)",
                "  saturation bounds        (4.48) holds, (4.49) does not hold, tight holds",
                "  bounds needed            v 0.1 m/s; omega 5.75 rad/s as printed, 0.8373 rad/s tight",
            ],
        ),
        (
            ["thesis-6.3", "--law", "cascade-saturated", "--duration", "1"],
            ["  saturation bounds        (3.43) holds, (3.44) holds", "  bounds                   (3.52) v bound "],
        ),
    ],
)
def test_simulate_prints_its_table_in_words(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], says: list[str]
) -> None:
    assert main(["simulate", *argv, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for line in says:
        assert line in out, out
    assert_plain_words(out.replace(str(tmp_path), "OUT"))


def test_simulate_save_rrd_writes_the_recording(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rrd = tmp_path / "run.rrd"
    assert (
        main(["simulate", "thesis-4.4", "--duration", "1", "--out", str(tmp_path / "o"), "--save-rrd", str(rrd)]) == 0
    )
    assert rrd.read_bytes()[:4] == b"RRF2" and rrd.stat().st_size > 10_000
