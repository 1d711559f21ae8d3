"""A law and a plant written from docs/api.md alone (its Plug-ins section's modules and entry
points, taken from the page as they stand) in a package of their own, installed with pip (into a
target folder put on PYTHONPATH) and found through their entry points (swarm.laws, swarm.plants): a scenario that names
them by entry-point name runs in the simulator (discrete and continuous), in lockstep with one
process per robot and in two hosts (both equal to the discrete simulation to 1e-9 m) and in realtime.

The package is a wheel made here (a zip of the modules and their .dist-info, entry_points.txt as
a pyproject's [project.entry-points] tables produce it), so that pip installs it offline without
a build backend."""

from __future__ import annotations

import base64
import hashlib
import json
import os
import re
import subprocess
import sys
import textwrap
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

import swarm

DOC = Path(__file__).resolve().parents[2] / "docs" / "api.md"
PACKAGE = "swarm_consensus"


def from_the_doc() -> tuple[dict[str, str], str]:
    """The package's modules (the ```python blocks of docs/api.md that start with a
    `# swarm_consensus/<file>` line) and its entry points (the ```toml block's tables, as
    entry_points.txt lists them), exactly as the page gives them."""
    text = DOC.read_text()
    modules = {}
    for block in re.findall(r"^```python\n(.*?)^```$", text, re.S | re.M):
        first = block.splitlines()[0]
        if first.startswith(f"# {PACKAGE}/"):
            modules[first[2:].strip()] = block
    toml = next(b for b in re.findall(r"^```toml\n(.*?)^```$", text, re.S | re.M) if "entry-points" in b)
    groups = tomllib.loads(toml)["project"]["entry-points"]
    entry_points = "".join(
        f"[{group}]\n" + "".join(f"{name} = {target}\n" for name, target in names.items()) + "\n"
        for group, names in groups.items()
    )
    return modules, entry_points


def scenario_text() -> str:
    return textwrap.dedent(
        """
        name = "installed-plugins"
        formation = "installed-plugins"
        duration_s = 2.0
        dt_s = 0.01

        [law]
        name = "consensus"
        k = 2.5

        [plant]
        kind = "lagged-unicycle"
        tau_s = 0.04

        [reference.trajectory]
        kind = "circle"
        centre = [3.5, 0.5]
        radius_m = 3.0
        rate_rad_s = -0.13
        phase_rad = 3.141592653589793

        [reference.shape]
        kind = "constant"
        offsets_m = [[-0.3, -0.17320508075688773], [0.3, -0.17320508075688773], [0.0, 0.34641016151377546]]

        [[robots]]
        id = 1
        initial = [0.9, 0.0, 1.3]

        [[robots]]
        id = 2
        initial = [0.5, 1.0, 1.8]

        [[robots]]
        id = 3
        initial = [-0.1, 0.3, 1.4]

        [graph]
        kind = "chain"
        """
    )


def wheel(folder: Path, files: dict[str, str], entry_points: str) -> Path:
    """swarm_consensus-0.1-py3-none-any.whl with `files` (path -> text) and its metadata."""
    info = f"{PACKAGE}-0.1.dist-info"
    files = {
        **files,
        f"{info}/METADATA": "Metadata-Version: 2.1\nName: swarm-consensus\nVersion: 0.1\n",
        f"{info}/WHEEL": "Wheel-Version: 1.0\nGenerator: tests/plugins\nRoot-Is-Purelib: true\nTag: py3-none-any\n",
        f"{info}/entry_points.txt": entry_points,
        f"{info}/top_level.txt": f"{PACKAGE}\n",
    }
    record = []
    for name, text in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(text.encode()).digest()).rstrip(b"=").decode()
        record.append(f"{name},sha256={digest},{len(text.encode())}")
    record.append(f"{info}/RECORD,,")
    path = folder / f"{PACKAGE}-0.1-py3-none-any.whl"
    with zipfile.ZipFile(path, "w") as z:
        for name, text in files.items():
            z.writestr(name, text)
        z.writestr(f"{info}/RECORD", "\n".join(record) + "\n")
    return path


def run(cmd: list[str], env: dict[str, str], cwd: Path, timeout: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout, check=False)


@pytest.mark.process
def test_a_pip_installed_package_is_found_by_its_entry_points_in_every_mode(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    modules, entry_points = from_the_doc()
    assert sorted(modules) == [f"{PACKAGE}/laws.py", f"{PACKAGE}/plants.py"], sorted(modules)
    whl = wheel(tmp_path, {f"{PACKAGE}/__init__.py": "", **modules}, entry_points)
    target = tmp_path / "site"
    pip = [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index"]
    done = run([*pip, "--target", str(target), str(whl)], dict(os.environ), tmp_path, 300)
    assert done.returncode == 0, done.stderr
    assert (target / PACKAGE / "laws.py").exists()
    assert (target / f"{PACKAGE}-0.1.dist-info" / "entry_points.txt").exists()

    elsewhere = tmp_path / "work"  # nowhere near the package's sources: only PYTHONPATH finds it
    elsewhere.mkdir()
    (elsewhere / "s.toml").write_text(scenario_text())
    env = {k: v for k, v in os.environ.items() if not k.upper().startswith("SWARM_")}
    env["PYTHONPATH"] = os.pathsep.join([str(target), str(Path(swarm.__file__).parents[1])])
    cli = [sys.executable, "-m", "swarm.cli"]
    runs = {  # every mode: the simulator (both), lockstep one process per robot and in two hosts, realtime
        "sim": ["simulate", "s.toml"],
        "continuous": ["simulate", "s.toml", "--mode", "continuous"],
        "lockstep": ["launch", "s.toml", "--mode", "lockstep", "--quiet"],
        "hosts": ["launch", "s.toml", "--mode", "lockstep", "--hosts", "2", "--quiet"],
        "realtime": ["launch", "s.toml", "--mode", "realtime", "--quiet"],
    }
    for out, args in runs.items():
        done = run([*cli, *args, "--out", out], env, elsewhere, 600)
        assert done.returncode == 0, (out, done.stdout[-2000:] + done.stderr[-2000:])
        summary = json.loads((elsewhere / out / "summary.json").read_text())
        assert summary["law"] == "consensus" and summary["plant"] == "lagged-unicycle", out
        if out not in ("sim", "continuous"):
            assert summary["runtime"]["stopped"] == "completed", (out, summary["runtime"])

    monkeypatch.syspath_prepend(str(target))  # reading the runs back validates their scenario: the plug-ins too
    got = {out: swarm.load_run(elsewhere / out) for out in runs}
    a = got["sim"]
    assert a.q.shape == (201, 3, 3)
    for out in ("lockstep", "hosts"):
        assert float(np.max(np.abs(a.q[..., :2] - got[out].q[..., :2]))) <= 1e-9, out
    assert float(np.max(np.abs(a.q[..., :2] - got["continuous"].q[..., :2]))) < 0.01  # zero-order hold vs exact
    for out in ("sim", "continuous", "realtime"):
        e = np.linalg.norm(got[out].e, axis=-1).max(axis=1)
        assert e[-1] < 0.7 * e[0], (out, e[[0, -1]])  # the installed law drives the installed plant
