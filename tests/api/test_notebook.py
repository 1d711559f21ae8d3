"""examples/quickstart.ipynb runs in a Jupyter kernel (nbclient, ipykernel's python3) from the
examples folder, and each cell says what it should: the scenario, the simulation's numbers (those
of swarm.simulate here), the figures as PNG, a completed lockstep run equal to the simulation,
and the custom law's formation error going down."""

from __future__ import annotations

import base64
import re
from pathlib import Path
from typing import Any

import nbformat
import pytest
from nbclient import NotebookClient

import swarm

NOTEBOOK = Path(__file__).resolve().parents[2] / "examples" / "quickstart.ipynb"
PNG = b"\x89PNG\r\n\x1a\n"

pytestmark = pytest.mark.process


def committed_without_outputs() -> Any:
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(not c.outputs and c.execution_count is None for c in code), "commit the notebook without outputs"
    return nb


def cell(nb: Any, marker: str) -> Any:
    """The code cell whose source holds `marker`."""
    found = [c for c in nb.cells if c.cell_type == "code" and marker in c.source]
    assert len(found) == 1, marker
    return found[0]


def printed(c: Any) -> str:
    return "".join(o.text for o in c.outputs if o.output_type == "stream" and o.name == "stdout")


def number(pattern: str, text: str) -> float:
    m = re.search(pattern, text)
    assert m, f"{pattern!r} not in {text!r}"
    return float(m.group(1))


def test_the_quickstart_notebook_runs_and_says_the_right_things() -> None:
    nb = committed_without_outputs()
    NotebookClient(
        nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOK.parent)}}
    ).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors, errors

    assert (
        printed(cell(nb, "%matplotlib inline")).strip()
        == "thesis-4.3.1: 3 robots, law tracking-coordination, dt 2 ms, 1 s"
    )
    expected = swarm.simulate(swarm.load_scenario("thesis-4.3.1", duration_s=1.0)).metrics
    said = printed(cell(nb, "sim = swarm.simulate(scenario)"))
    assert f"peak {expected['I_peak']:.4g}, final {expected['I_final']:.4g}" in said, said
    assert "samples=501" in said

    links = printed(cell(nb, "sim.to_pandas()"))
    assert re.search(r"1\s+2\s+0\.0\s+1\.0", links) and re.search(r"2\s+3\s+0\.0\s+1\.0", links), links
    for marker in ('sim.plot("paths")', 'sim.plot("index_I")'):
        images = [o.data["image/png"] for o in cell(nb, marker).outputs if "image/png" in o.get("data", {})]
        assert len(images) == 1, marker
        png = base64.b64decode(images[0])
        assert png.startswith(PNG) and len(png) > 10_000, marker

    assert "outcome: completed" in printed(cell(nb, "swarm.launch_async("))
    difference = number(r"lockstep vs simulation: (\S+) m over 501 samples", printed(cell(nb, "difference =")))
    assert difference <= 1e-9

    start = number(r"formation error (\S+) m ->", printed(cell(nb, "register_law(")))
    end = number(r"-> (\S+) m", printed(cell(nb, "register_law(")))
    assert start > 1.0 and end < start / 10
