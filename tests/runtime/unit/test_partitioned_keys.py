"""Range-partitioned key space: cells, subscriptions that follow the robot, same neighbours as flat
(over the in-memory bus: a formation's nodes in one process)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from swarm.cli import main as swarm
from swarm.runtime.node.cells import cell_of, cells_around
from swarm.runtime.protocol.keys import Keys
from swarm.scenario.demo import lattice_demo
from swarm.sim import simulate

from .formation_in_memory import run_in_memory, trajectory


def test_cells_and_keys() -> None:
    assert cell_of((0.0, 0.0), 1.0) == (0, 0)
    assert cell_of((-0.001, 2.5), 1.0) == (-1, 2)
    assert len(cells_around((3, -4))) == 9 and (2, -5) in cells_around((3, -4))
    k = Keys("f")
    assert k.cell_state((-1, 2), 7) == "swarm/f/cell/-1/2/agent/7/state"
    assert k.agent_of(k.cell_state((-1, 2), 7)) == 7 and k.agent_of(k.state(7)) == 7
    assert k.agent_of("swarm/f/cell/1/2/agent/x/state") is None and k.agent_of("swarm/g/agent/1/state") is None
    assert k.agent_of(k.alive(7)) == 7 and k.agent_of(k.agent_perturb(7)) == 7 and k.agent_of(k.view(7)) == 7
    odd = ("cell/1/2", "alive/7/x", "perturb", "cell/1/2/alive/7", "supervisor/alive")
    for bad in (f"swarm/f/{key}" for key in odd):
        assert k.agent_of(bad) is None, bad


def test_every_point_within_a_cell_of_a_robot_is_in_its_nine_cells() -> None:
    rng = np.random.default_rng(3)
    cell = 1.0
    for _ in range(2000):
        a = rng.uniform(-5, 5, 2)
        b = a + rng.uniform(-1, 1, 2) * cell / np.sqrt(2)  # |b - a| < cell
        assert cell_of(tuple(b), cell) in cells_around(cell_of(tuple(a), cell))


def test_cell_must_cover_the_range(capsys: pytest.CaptureFixture[str]) -> None:
    s = lattice_demo(9)
    with pytest.raises(ValueError, match="must exceed radius_m"):
        s.replace(graph={**s.graph.model_dump(), "cell_m": 0.6})
    with pytest.raises(ValueError, match="needs a speed bound"):
        s.replace(graph={**s.graph.model_dump(), "cell_m": 1.0}, limits={})
    assert swarm(["launch", "thesis-4.3.1", "--cell", "1", "--quiet"]) != 0
    assert "fixed graph" in capsys.readouterr().err


def neighbour_rows(run: Path) -> list[tuple[str, str, str, str]]:
    with (run / "neighbours.csv").open() as fh:
        return [(r["t"], r["agent"], r["neighbours"], r["cell"]) for r in csv.DictReader(fh)]


def test_partitioned_lockstep_equals_flat_and_the_simulation(tmp_path: Path) -> None:
    n, duration = 16, 12.0
    flat = lattice_demo(n, duration_s=duration)
    cells = flat.replace(graph={**flat.graph.model_dump(), "cell_m": 1.0})
    hosts = [list(range(1, 9)), *([i] for i in range(9, n + 1))]  # a node of eight robots, eight of one
    runs = {}
    for name, s in (("flat", flat), ("cells", cells)):
        out = tmp_path / name
        summary, _ = run_in_memory(s, out, "lockstep", hosts)
        assert summary["runtime"]["stopped"] == "completed", summary["runtime"]
        runs[name] = out
    got = {name: trajectory(out, n) for name, out in runs.items()}
    # The formation drives east across cell boundaries: most robots change cell during the run.
    x = got["cells"]["x"]
    crossed = [i for i in range(n) if len({int(np.floor(v)) for v in x[:, i]}) > 1]
    assert len(crossed) >= n // 2, crossed
    # Each agent listened around the cell it was in, tick by tick (its subscriptions followed it).
    rows = neighbour_rows(runs["cells"])
    period = 0.05
    for t, agent, _, cell in rows:
        k, i = round(float(t) / period), int(agent) - 1
        assert tuple(map(int, cell.split())) == cell_of((x[k, i], got["cells"]["y"][k, i]), 1.0), (t, agent)
    # Same neighbour set at every tick and agent, same trajectories (bit for bit), and = discrete.
    assert [r[:3] for r in rows] == [r[:3] for r in neighbour_rows(runs["flat"])]
    for key in ("x", "y", "theta"):
        assert np.array_equal(got["cells"][key], got["flat"][key])
    sim = simulate(flat)
    assert np.max(np.hypot(x - sim.q[..., 0], got["cells"]["y"] - sim.q[..., 1])) <= 1e-9
