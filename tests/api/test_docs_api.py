"""Every ```python block of docs/api.md runs, each on its own in a temporary directory: those that
launch processes in the process-marked test, the others here."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "api.md"
BLOCK = re.compile(r"^```python\n(.*?)^```$", re.S | re.M)
LAUNCHES = re.compile(r"\bswarm\.launch(_async)?\(")


def blocks() -> list[str]:
    return BLOCK.findall(DOC.read_text())


def run_block(code: str, where: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> str:
    monkeypatch.chdir(where)
    exec(compile(code, f"{DOC}:block", "exec"), {"__name__": "__api_md__"})
    return capsys.readouterr().out


def test_the_doc_has_its_examples_and_the_plugins_section() -> None:
    text = DOC.read_text()
    assert len(blocks()) >= 8 and sum(bool(LAUNCHES.search(b)) for b in blocks()) == 2
    assert "## Plug-ins" in text and "tests/plugins/test_installed_package.py" in text


def test_the_examples_that_need_no_processes_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    said = [run_block(b, tmp_path, monkeypatch, capsys) for b in blocks() if not LAUNCHES.search(b)]
    assert said[0].startswith("thesis-4.3.1 3 robots, tracking-coordination")
    assert "duration_s=-1: duration_s: must be greater than 0" in said[1]
    assert said[2].startswith("Run('thesis-4.3.1', mode='discrete', robots=3")
    assert "['coordination_errors', 'edges', 'index_I', 'lyapunov_V', 'paths', 'tracking_errors']" in said[4]
    assert (tmp_path / "paths.svg").stat().st_size > 0
    assert said[5].strip() == "True True" and (tmp_path / "runs" / "api-431" / "summary.json").exists()


@pytest.mark.process
def test_the_examples_that_launch_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    said = [run_block(b, tmp_path, monkeypatch, capsys) for b in blocks() if LAUNCHES.search(b)]
    assert said[0].strip() == "completed 0.0", said[0]
    assert said[1].strip() == "lockstep 3 completed", said[1]
