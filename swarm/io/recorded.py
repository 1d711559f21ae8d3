"""A results directory (docs/results.md, swarm/results.py) read back for the replay and the links
figure: the run on its sample grid, which robot samples were recorded, and the graph's links.

The same reader serves a simulated run (`swarm simulate --out DIR`) and a launched one (`swarm
launch --out DIR`): the links come from neighbours.csv when the run has one (what each robot said it
coupled with: a link is a pair listing each other), else from the edge-added / edge-removed events.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swarm.core.geometry import FloatArray
from swarm.core.graph import BoolArray
from swarm.core.run import Run
from swarm.exceptions import SwarmError
from swarm.io.links import adjacency_from_events
from swarm.results import TRAJECTORY_HEADER, read_trajectory_csv
from swarm.scenario import Scenario

REQUIRED = ("trajectory.csv", "scenario.json")
DENSE_LISTING_MAX = 200_000_000  # T x N x N bytes of neighbours.csv read as one array; past it, the events


@dataclass(frozen=True)
class Recorded:
    """A recorded run: `run` on the grid of every sample time (gaps forward-filled), `present`
    (T, N) the robot samples the directory holds, the scenario, mode and summary."""

    directory: Path
    run: Run
    present: BoolArray
    scenario: Scenario
    mode: str
    summary: dict[str, Any]
    filter_active: FloatArray | None  # (T,) robots whose safety filter acted (proximity.csv), NaN unknown

    @property
    def samples(self) -> int:
        """Robot samples recorded (rows of trajectory.csv)."""
        return int(self.present.sum())


def _trajectory(path: Path) -> dict[str, np.ndarray]:
    """trajectory.csv's columns (swarm.results.read_trajectory_csv); through pandas when it is
    installed (3 s instead of 10 s for thesis-6.4's 720 012 rows, the same numbers)."""
    try:
        import pandas as pd
    except ImportError:
        return read_trajectory_csv(path)
    frame = pd.read_csv(path)
    if list(frame.columns) != TRAJECTORY_HEADER:
        return read_trajectory_csv(path)  # (which says what is wrong with the header)
    cols = {name: frame[name].to_numpy(dtype=float) for name in TRAJECTORY_HEADER}
    cols["agent"] = cols["agent"].astype(int)
    return cols


def _filled(a: FloatArray) -> FloatArray:
    """NaN samples (T, N) of a robot take its previous sample's value (its first sample's before
    it; 0 for a robot never recorded): swarm.core.run.forward_fill, vectorised."""
    gap = np.isnan(a)
    if not gap.any():
        return a
    rows = np.arange(a.shape[0])[:, None]
    last = np.maximum.accumulate(np.where(gap, 0, rows), axis=0)
    have = np.maximum.accumulate(~gap, axis=0)
    first = np.argmax(~gap, axis=0)
    out = np.where(have, a[last, np.arange(a.shape[1])], a[first, np.arange(a.shape[1])])
    return np.nan_to_num(out)


def _read_events(run_dir: Path) -> list[dict[str, Any]]:
    path = run_dir / "events.jsonl"
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _listing_adjacency(path: Path, times: FloatArray, n: int) -> np.ndarray:
    """(T, N, N) bool: who robot i listed as a neighbour at each sample (neighbours.csv); a robot
    without a row at a sample listed nobody."""
    listed = np.zeros((times.size, n, n), dtype=bool)
    with path.open() as fh:
        next(fh, None)
        for line in fh:
            t, agent, nbrs = line.split(",", 3)[:3]
            if not nbrs.strip():
                continue
            k = int(np.searchsorted(times, float(t) - 1e-9))
            if k < times.size:
                listed[k, int(agent) - 1, [int(x) - 1 for x in nbrs.split()]] = True
    return listed


def _proximity(path: Path, times: FloatArray) -> tuple[FloatArray | None, FloatArray | None]:
    """proximity.csv's closest-pair distance and filter-active count on the grid (NaN where empty)."""
    if not path.exists():
        return None, None
    with path.open() as fh:
        rows = [line.rstrip("\n").split(",") for line in fh][1:]
    dist, active = np.full(times.size, np.nan), np.full(times.size, np.nan)
    for r in rows:
        k = int(np.searchsorted(times, float(r[0]) - 1e-9))
        if k < times.size:
            dist[k] = float(r[1]) if r[1] else np.nan
            active[k] = float(r[4]) if len(r) > 4 and r[4] else np.nan
    return dist, active


def load_recorded(run_dir: Path) -> Recorded:
    """Read a results directory; SwarmError if it is not one (what is missing, and what makes one)."""
    run_dir = Path(run_dir)
    missing = [name for name in REQUIRED if not (run_dir / name).exists()]
    if missing:
        raise SwarmError(
            f"{run_dir} is not a run directory (no {', '.join(missing)}): "
            "give the --out directory of `swarm simulate` or `swarm launch`"
        )
    scenario = Scenario.model_validate_json((run_dir / "scenario.json").read_text())
    summary_path = run_dir / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    events = _read_events(run_dir)
    cols = _trajectory(run_dir / "trajectory.csv")
    if cols["t"].size == 0:
        raise SwarmError(f"{run_dir}/trajectory.csv has no samples: the run recorded nothing to replay")
    times = np.unique(cols["t"])
    n = max(int(cols["agent"].max()), scenario.size)
    k, i = np.searchsorted(times, cols["t"]), cols["agent"] - 1
    present = np.zeros((times.size, n), dtype=bool)
    present[k, i] = True
    grid: dict[str, FloatArray] = {}
    for name in ("x", "y", "theta", "x_d", "y_d", "theta_d", "e_x", "e_y", "theta_e", "v", "omega"):
        a = np.full((times.size, n), np.nan)
        a[k, i] = cols[name]
        grid[name] = _filled(a)
    listing = run_dir / "neighbours.csv"
    if listing.exists() and times.size * n * n <= DENSE_LISTING_MAX:
        adjacency = _listing_adjacency(listing, times, n)
        adjacency &= adjacency.transpose(0, 2, 1)
    else:
        adjacency = adjacency_from_events(times, n, events)
    v, w = grid["v"], grid["omega"]
    run = Run(
        t=times,
        q=np.stack((grid["x"], grid["y"], grid["theta"]), axis=-1),
        p_d=np.stack((grid["x_d"], grid["y_d"]), axis=-1),
        theta_d=grid["theta_d"],
        e=np.stack((grid["e_x"], grid["e_y"]), axis=-1),
        theta_e=grid["theta_e"],
        v=v,
        omega=w,
        v_applied=v,
        omega_applied=w,
        adjacency=adjacency,
        events=events,
    )
    dist, active = _proximity(run_dir / "proximity.csv", times)
    if dist is not None and not np.isnan(dist).all():
        run.min_distance = dist
        run.min_pair = np.zeros((times.size, 2), dtype=np.int64)  # (the pair is not replayed)
    mode = str(summary.get("mode") or "discrete")
    return Recorded(run_dir, run, present, scenario, mode, summary, active)
