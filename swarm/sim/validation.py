"""Cross-checks between simulator modes: how far the sampled loop is from the continuous one."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from swarm.scenario import Scenario
from swarm.sim import simulate_continuous, simulate_discrete


def mode_difference(s: Scenario, dts: list[float]) -> list[dict[str, Any]]:
    """RMS and max position difference of discrete runs at each dt against one continuous run.

    The continuous run is sampled on the coarsest dt's grid; each discrete run is compared on it
    (every dt must divide the coarsest one).
    """
    coarse = max(dts)
    reference = simulate_continuous(s.replace(dt_s=coarse))
    rows = []
    for dt in dts:
        ratio = coarse / dt
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"dt = {dt} does not divide the coarsest dt = {coarse}")
        run = simulate_discrete(s.replace(dt_s=dt))
        q = run.q[:: int(round(ratio))][: reference.t.size]
        diff = np.linalg.norm(q[..., :2] - reference.q[..., :2], axis=-1)
        rows.append({"dt_s": dt, "rms_m": float(np.sqrt(np.mean(diff**2))), "max_m": float(diff.max())})
    return rows


def run_against_simulation(run_dir: Path, mode: str = "continuous") -> dict[str, Any]:
    """Position difference of a recorded run (any recorder) against the simulator on its scenario.

    The scenario is read from the run's scenario.json; the simulation uses the run's sample grid.
    Samples the recording lacks are skipped.
    """
    from swarm.results import read_trajectory_csv
    from swarm.sim import simulate

    scenario = Scenario.model_validate_json((run_dir / "scenario.json").read_text())
    summary = json.loads((run_dir / "summary.json").read_text())
    period = float(summary.get("runtime", {}).get("period_s", scenario.dt_s))
    cols = read_trajectory_csv(run_dir / "trajectory.csv")
    t_end = float(cols["t"].max())
    sim = simulate(scenario.replace(dt_s=period, duration_s=t_end), mode)  # type: ignore[arg-type]
    k = np.rint(cols["t"] / period).astype(int)
    i = cols["agent"] - 1
    ok = k < sim.t.size
    diff = np.hypot(cols["x"][ok] - sim.q[k[ok], i[ok], 0], cols["y"][ok] - sim.q[k[ok], i[ok], 1])
    l_end = scenario.reference.shape.evaluate(np.array([sim.t[-1]])).l[0]
    from swarm.core.metrics import formation_index

    return {
        "scenario": scenario.name,
        "against": mode,
        "samples": int(ok.sum()),
        "rms_m": float(np.sqrt(np.mean(diff**2))),
        "max_m": float(diff.max()),
        "final_I_run": summary["metrics"]["I_final"],
        "final_I_sim": float(formation_index(sim.q[-1, :, :2], l_end)),
        "t_end_s": t_end,
    }
