"""Bad plug-ins get clear answers before anything starts: `swarm simulate` on a scenario naming an
import error, a missing method, a wrong output shape, non-finite output at start (the law called
once on a sample batch when the scenario is validated) prints one line naming the plug-in and
the problem, and exits 2."""

from __future__ import annotations

from pathlib import Path

import pytest

import swarm
from swarm.cli import main

SCENARIOS = Path(swarm.__file__).parent / "scenario" / "scenarios"
SAMPLE = "tests.plugins.sample_plugins"


def scenario_with_law(folder: Path, law: str) -> Path:
    """thesis-4.4 (4 robots, all-to-all) with [law] replaced by `law` (TOML lines), 2 s."""
    lines = (SCENARIOS / "thesis-4.4.toml").read_text().splitlines()
    start = lines.index("[law]")
    end = next(i for i in range(start + 1, len(lines)) if lines[i].startswith("["))
    text = "\n".join([*lines[:start], "[law]", law, *lines[end:]]).replace("duration_s = 60.0", "duration_s = 2.0")
    path = folder / "scenario.toml"
    path.write_text(text + "\n")
    return path


def one_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize(
    ("law", "says"),
    [
        # an import error: the module beside the scenario needs a package that is not installed
        (
            'name = "needs_missing_dependency:Law"',
            r"law plug-in 'needs_missing_dependency:Law': importing 'needs_missing_dependency' failed: "
            r"No module named 'a_package_nobody_installed'",
        ),
        (
            f'name = "{SAMPLE}:NoCall"',
            rf"law plug-in '{SAMPLE}:NoCall': NoCall has no __call__\(self, x: LawInputs\) method",
        ),
        (
            f'name = "{SAMPLE}:WrongShape"',
            rf"law plug-in '{SAMPLE}:WrongShape' returned arrays of shapes \(4, 2\) and \(4,\) "
            r"for a batch of 4 robots; each must be \(4,\)",
        ),
        (
            f'name = "{SAMPLE}:NaNFromStart"',
            rf"law plug-in '{SAMPLE}:NaNFromStart' returned non-finite inputs \(NaN or inf\) "
            r"for robot\(s\) 1, 2, 3, 4 on a sample batch \(the initial states, t = 0\)",
        ),
        (
            'name = "no_such_law"',
            r"law 'no_such_law' is neither built in \(.*\) nor an installed plug-in "
            r"\(entry points in group 'swarm.laws'",
        ),
        (
            f'name = "{SAMPLE}:Follow"\nk = -2.0',
            rf"law plug-in '{SAMPLE}:Follow': invalid parameters: k: Input should be greater than 0",
        ),
    ],
    ids=["import-error", "missing-method", "wrong-shape", "nan-at-start", "unknown-name", "bad-params"],
)
def test_a_bad_law_is_refused_in_one_line_with_exit_code_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], law: str, says: str
) -> None:
    (tmp_path / "needs_missing_dependency.py").write_text("import a_package_nobody_installed\n\nLaw = None\n")
    path = scenario_with_law(tmp_path, law)
    err = one_line(capsys, ["simulate", str(path), "--out", str(tmp_path / "out")])
    assert err.startswith(f"swarm: {path}: invalid scenario:"), err
    assert pytest.importorskip("re").search(says, err), err
    assert not (tmp_path / "out").exists()  # nothing ran


def test_a_bad_plant_is_refused_in_one_line_with_exit_code_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = scenario_with_law(tmp_path, f'name = "{SAMPLE}:PointLaw"\n\n[plant]\nkind = "{SAMPLE}:PointNoRate"')
    text = path.read_text().replace('preset = "epuck"', "")
    path.write_text(text)
    err = one_line(capsys, ["simulate", str(path), "--out", str(tmp_path / "out")])
    assert f"plant plug-in '{SAMPLE}:PointNoRate': PointNoRate has no rate(self, state, u1, u2) method" in err, err


def test_a_good_plug_in_law_and_plant_simulate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = scenario_with_law(tmp_path, f'name = "{SAMPLE}:PointLaw"\n\n[plant]\nkind = "{SAMPLE}:Point"')
    path.write_text(path.read_text().replace('preset = "epuck"', ""))
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 0, capsys.readouterr().err
    run = swarm.load_run(tmp_path / "out")
    assert run.e.shape == (101, 4, 2) and float(abs(run.e[-1]).max()) < float(abs(run.e[0]).max()) / 10
