"""`swarm compare`'s verdicts say what is unsupported and why: the laws a finding does not hold
for, with their numbers and which way they went, and the laws it was not judged on, with the cause
(was: "not supported (7 of 10 laws)")."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from swarm.cli import main
from swarm.io.compare import GainVariant
from swarm.io.compare_report import judge, verdict_words

ST, SC = GainVariant("strong-tracking", 4.0, 1.0), GainVariant("strong-coupling", 1.0, 4.0)


def numbers(track: float, coord: float, exc: float | None, tracks: bool = True) -> dict[str, object]:
    return {"tracking_rms_m": track, "coordination_rms_m": coord, "excursion_m": exc, "tracks": tracks}


def findings(runs: dict[tuple[str, str], dict[str, object]], variants: list[GainVariant]) -> dict[str, str]:
    return {c["finding"]: verdict_words(c) for c in judge(runs, variants)}


def test_a_verdict_names_the_laws_it_fails_for_with_their_numbers() -> None:
    runs = {
        ("a", "nominal"): numbers(0.10, 0.05, 0.02),
        ("a", "strong-tracking"): numbers(0.12, 0.05, 0.01),  # tracking error rose
        ("b", "nominal"): numbers(0.20, 0.05, 0.02),
        ("b", "strong-tracking"): numbers(0.199, 0.05, 0.01),  # fell by 0.5 %: not enough
        ("c", "nominal"): numbers(0.10, 0.05, 0.02),
        ("c", "strong-tracking"): numbers(0.05, 0.05, 0.01),  # holds
        ("p", "nominal"): numbers(0.3, 0.05, 0.2, tracks=False),
    }
    said = findings(runs, [ST, SC])
    assert said["tracking-error"] == (
        "not supported: holds for 1 of 3 laws (RMS ‖e‖ [m], nominal → strong-tracking); "
        "not for a (0.1 m → 0.12 m, +20.0 %: rose instead; the finding needs it to fall); "
        "b (0.2 m → 0.199 m, -0.5 %: fell by less than 1%; the finding needs it to fall); "
        "not judged on p (no tracking gains: pure coordination)"
    )
    assert said["tracking-excursion"] == (
        "supported: holds for each of the 3 laws judged (excursion [m], nominal → strong-tracking); "
        "not judged on p (no tracking gains: pure coordination)"
    )
    # No strong-coupling run of any law: not judged, and the reason says which run is missing.
    assert said["coupling-shape"] == "not judged on a, b, c and p (no strong-coupling run)"


def test_a_finding_without_its_variant_or_a_perturbation_says_so() -> None:
    runs = {("a", "nominal"): numbers(0.1, 0.05, None), ("a", "strong-coupling"): numbers(0.1, 0.02, None)}
    said = findings(runs, [SC])
    assert said["tracking-error"] == (
        "not judged: the controllers file has no gain variant with tracking stronger than coupling"
    )
    assert said["coupling-excursion"] == "not judged on a (no perturbation to measure an excursion after)"
    assert said["coupling-shape"] == (
        "supported: holds for the one law judged (RMS max ‖σ‖ [m], nominal → strong-coupling)"
    )


def test_compare_prints_and_writes_the_reasons(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    argv = ["compare", "thesis-6.3", "--laws", "tracking-coordination,pure-coordination"]
    assert main([*argv, "--variants", "strong-coupling", "--duration", "2", "--format", "svg"]) == 0
    out = tmp_path / "runs" / "thesis-6.3-compare"  # the --out rule
    said = capsys.readouterr().out
    assert (
        "swarm compare: stronger tracking gains → robots track their own paths: not judged on "
        "tracking-coordination (no strong-tracking run), pure-coordination (no tracking gains: pure coordination)\n"
    ) in said
    assert (
        "swarm compare: stronger coupling gains → unperturbed robots leave their paths to keep it: not judged on "
        "tracking-coordination (no perturbation to measure an excursion after), "
        "pure-coordination (no tracking gains: pure coordination)\n"
    ) in said
    md = (out / "compare.md").read_text()
    for line in said.splitlines():
        if ": not judged" in line or "supported" in line:
            assert "- " + line.removeprefix("swarm compare: ") in md
    data = json.loads((out / "compare.json").read_text())
    shape = next(c for c in data["findings"] if c["finding"] == "coupling-shape")
    assert shape["judged"] == 2 and shape["not_judged"] == []
    figures = sorted(p.name for p in out.iterdir() if p.suffix != ".md" and p.suffix != ".json")
    assert figures and all(name.endswith(".svg") for name in figures)
