"""`swarm.Run`: one run of a scenario (simulated, launched or read back) with its arrays, frames,
metrics and figures, and `swarm.load_run`."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from swarm.core.geometry import FloatArray
from swarm.core.graph import BoolArray
from swarm.core.run import Run as CoreRun
from swarm.exceptions import SwarmError
from swarm.scenario import Scenario

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from swarm.api.frames import EdgeForm, Frames
    from swarm.runtime.launch.result import LaunchResult

#: What makes a directory hold a run (swarm/cli/flags.py's RUN_FILES).
HELD = ("summary.json", "trajectory.csv", "stream")


@dataclass
class Run:
    """A run of `scenario`: samples at times t (T,) of N robots, arrays (T, N, ...) as
    swarm.core.run.Run holds them (`raw`), and summary.json's content (`summary`).

    `present` (T, N) marks the samples a launched run recorded (None: all of them); `path` is the
    results directory it was read from or saved to; `launch` what `swarm.launch` ended with.
    """

    raw: CoreRun
    scenario: Scenario
    summary: dict[str, Any]
    present: BoolArray | None = None
    path: Path | None = None
    launch: LaunchResult | None = field(default=None, repr=False)

    def __repr__(self) -> str:
        where = f", path={str(self.path)!r}" if self.path is not None else ""
        return (
            f"Run({self.scenario.name!r}, mode={self.mode!r}, robots={self.size}, samples={self.t.size}, "
            f"t=0..{self.t[-1]:g} s{where})"
        )

    # ---- arrays
    @property
    def t(self) -> FloatArray:
        return self.raw.t

    @property
    def q(self) -> FloatArray:
        """Poses (x, y, theta), (T, N, 3)."""
        return self.raw.q

    @property
    def p_d(self) -> FloatArray:
        """Desired positions, (T, N, 2)."""
        return self.raw.p_d

    @property
    def theta_d(self) -> FloatArray:
        return self.raw.theta_d

    @property
    def e(self) -> FloatArray:
        """World-frame tracking errors e_i = p_i - p_i^d, (T, N, 2)."""
        return self.raw.e

    @property
    def theta_e(self) -> FloatArray:
        return self.raw.theta_e

    @property
    def v(self) -> FloatArray:
        """Speeds the law commanded, (T, N) (NaN in a run read back: the results keep the applied ones)."""
        return self.raw.v

    @property
    def omega(self) -> FloatArray:
        return self.raw.omega

    @property
    def v_applied(self) -> FloatArray:
        """Speeds after the actuator limits (3.35), (T, N)."""
        return self.raw.v_applied

    @property
    def omega_applied(self) -> FloatArray:
        return self.raw.omega_applied

    @property
    def adjacency(self) -> BoolArray:
        """The graph in force at each sample, (T, N, N) bool."""
        return np.asarray(self.raw.adjacency, dtype=bool)

    @property
    def events(self) -> list[dict[str, object]]:
        """Perturbations, edge changes and (launched runs) the runtime's events, as in events.jsonl."""
        return self.raw.events

    @property
    def size(self) -> int:
        return self.raw.size

    @property
    def mode(self) -> str:
        """discrete, continuous, lockstep or realtime."""
        return str(self.summary.get("mode", "?"))

    # ---- numbers
    @property
    def metrics(self) -> dict[str, Any]:
        """summary.json's "metrics": I, V, final errors, settle times, input maxima, edges."""
        metrics: dict[str, Any] = self.summary.get("metrics", {})
        return metrics

    @property
    def outcome(self) -> str:
        """How a launched run ended (completed, degraded, aborted, interrupted); "completed" for a simulation."""
        runtime = self.summary.get("runtime")
        return str(runtime.get("stopped", "?")) if isinstance(runtime, dict) else "completed"

    @cached_property
    def series(self) -> dict[str, Any]:
        """The metrics over time (swarm.results.run_metrics): I, V (and V_function), e_norm,
        sigma_max, edges, each (T,) or (T, N)."""
        from swarm.results import run_metrics

        return run_metrics(self.raw, self.scenario)

    def to_pandas(self, edges: EdgeForm = "intervals") -> Frames:
        """(states, edges) DataFrames: the samples in long form and the graph's links, as
        intervals or as samples (swarm/api/frames.py says the columns)."""
        from swarm.api.frames import Frames, edge_frame, state_frame

        return Frames(state_frame(self.raw, self.present), edge_frame(self.raw, edges))

    # ---- figures
    def plot(self, kind: str = "paths") -> Figure:
        """One of the thesis-style figures, as a matplotlib Figure: paths, tracking_errors,
        coordination_errors, index_I, lyapunov_V, edges (the files of `swarm simulate --plot`)."""
        from swarm.core.metrics import phase_starts
        from swarm.io.figures import figure

        return figure(kind, self.t, self.q, self.p_d, self.e, self.series, phase_starts(self.events))

    def plot_all(self) -> dict[str, Figure]:
        """Every figure, by kind."""
        from swarm.io.figures import KINDS

        return {kind: self.plot(kind) for kind in KINDS}

    # ---- results directory
    def save(self, path: str | Path, *, overwrite: bool = False) -> Path:
        """Write the results directory (swarm/results.py's format: trajectory.csv, summary.json,
        events.jsonl, scenario.json, proximity.csv) that load_run reads; refuses a directory
        that holds a run unless `overwrite`. Returns the directory."""
        from swarm.results import write_results

        out = Path(path)
        refuse_held(out, overwrite)
        write_results(self.raw, self.scenario, self.summary, out, self.present)
        self.path = out
        return out


def refuse_held(out: Path, overwrite: bool) -> None:
    held = [name for name in HELD if (out / name).exists()]
    if held and not overwrite:
        raise SwarmError(f"{out} already holds a run ({', '.join(held)}): give another directory, or overwrite=True")


def load_run(path: str | Path) -> Run:
    """The run in the results directory `path` (written by `swarm simulate --out`, `swarm launch`
    or Run.save), read by swarm/io/recorded.py. What the format does not keep comes back as: the
    commanded inputs v, omega as NaN (trajectory.csv holds the applied ones; summary.json keeps the
    commanded maxima), no plant states beyond the pose and no safety-filter arrays; the closest
    pairs are recomputed from the positions. Samples a launched run did not record are filled
    from the robot's previous one and marked in `present`."""
    from swarm.io.recorded import load_recorded

    out = Path(path)
    recorded = load_recorded(out)
    raw = recorded.run
    raw.v, raw.omega = np.full_like(raw.v_applied, np.nan), np.full_like(raw.omega_applied, np.nan)
    raw.min_distance = raw.min_pair = None  # recomputed from q when asked for (the pair is not stored)
    present = None if recorded.present.all() else recorded.present
    return Run(raw, recorded.scenario, recorded.summary, present, out)


def temporary_dir(scenario: Scenario, mode: str) -> Path:
    """A new directory for a run's results when none is given."""
    return Path(tempfile.mkdtemp(prefix=f"swarm-{scenario.name}-{mode}-"))
