"""A formation law that is not in swarm, run in every mode: `python examples/custom_law.py`.

The law (docs/api.md, Plug-ins): a consensus of the robots' world-frame errors drives a tracking law of
Kanayama's form on each unicycle,

    xi_i = e_i + k_c sum_j (e_i - e_j)               (j: the robot's neighbours in the graph)
    (x_i, y_i) = R(theta_i)^T xi_i                    (in the robot's frame)
    v_i = v_i^d cos(theta_i^e) + k_x x_i
    omega_i = omega_i^d + v_i^d (k_y y_i + k_theta sin(theta_i^e))

with e_i = p_i^d - p_i. The scenario names it by import path, "custom_law:Consensus": this file
is the module (the script's folder is on sys.path, and swarm puts it on its child processes'
PYTHONPATH). It runs in the simulator, in lockstep with one process per robot and with two hosts,
and in realtime; lockstep must equal the discrete simulation to 1e-9 m in both layouts.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from swarm.core.geometry import FloatArray
from swarm.core.laws.protocol import LawInputs


class Consensus:
    """The module docstring's law, vectorised over the B robots of a batch."""

    plants: ClassVar[tuple[str, ...]] = ("unicycle",)  # it commands (v, omega)
    reads: ClassVar[tuple[str, ...]] = ()  # of its neighbours: e_j only (e and theta_e always come)

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid", frozen=True)

        k_x: float = Field(1.0, gt=0)
        k_y: float = Field(4.0, gt=0)
        k_theta: float = Field(2.0, gt=0)
        k_c: float = Field(0.5, ge=0, description="consensus gain")

    def __init__(self, params: Params) -> None:
        self.p = params

    def __call__(self, x: LawInputs) -> tuple[FloatArray, FloatArray]:
        p = self.p
        neighbour = (x.nbrs.index >= 0)[..., None]  # (B, K, 1): slots that hold a neighbour
        disagreement = np.sum(np.where(neighbour, x.e[:, None, :] - x.nbrs.e, 0.0), axis=1)
        xi = x.e + p.k_c * disagreement
        c, s = np.cos(x.theta), np.sin(x.theta)
        ex, ey = c * xi[:, 0] + s * xi[:, 1], -s * xi[:, 0] + c * xi[:, 1]
        v = x.v_d * np.cos(x.theta_e) + p.k_x * ex
        omega = x.omega_d + x.v_d * (p.k_y * ey + p.k_theta * np.sin(x.theta_e))
        return v, omega


LAW = {"name": "custom_law:Consensus", "k_x": 1.5, "k_y": 6.0, "k_theta": 3.0, "k_c": 0.4}


def scenario():  # type: ignore[no-untyped-def]
    """thesis-4.3.1's circle and triangle under the consensus law, 4 s at 5 ms, robots 0.3 m off."""
    import swarm

    base = swarm.load_scenario("thesis-4.3.1")
    robots = [
        {"id": 1, "initial": [0.9, 0.0, 1.3]},
        {"id": 2, "initial": [0.5, 1.0, 1.8]},
        {"id": 3, "initial": [-0.1, 0.3, 1.4]},
    ]
    return swarm.load_scenario(
        base, name="custom-law", law=LAW, robots=robots, duration_s=4.0, dt_s=0.005, perturbations=[]
    )


def formation_error(run) -> float:  # type: ignore[no-untyped-def]
    """max_i |e_i| at the end of the run (m)."""
    return float(np.max(np.linalg.norm(run.e[-1], axis=-1)))


def main() -> int:
    import swarm

    s = scenario()
    sim = swarm.simulate(s)
    e0 = float(np.max(np.linalg.norm(sim.e[0], axis=-1)))
    print(f"simulator (discrete): formation error {e0:.4f} m -> {formation_error(sim):.6f} m")
    cont = swarm.simulate(s, "continuous")
    print(f"simulator (continuous): final formation error {formation_error(cont):.6f} m")
    worst = 0.0
    for hosts, label in ((0, "one process per robot"), (2, "two hosts")):
        run = swarm.launch(s, "lockstep", hosts=hosts)
        if run.q.shape != sim.q.shape:  # a launch that did not run whole (see its logs)
            got = f"{run.q.shape[0]} of {sim.q.shape[0]} samples"
            print(f"lockstep ({label}): outcome {run.outcome}, {got} in {run.path}")
            return 1
        diff = float(np.max(np.abs(run.q[..., :2] - sim.q[..., :2])))
        worst = max(worst, diff)
        print(f"lockstep ({label}): final formation error {formation_error(run):.6f} m, "
              f"outcome {run.outcome}, max |lockstep - discrete| = {diff:.3g} m")  # fmt: skip
    rt = swarm.launch(s, "realtime")
    print(f"realtime: final formation error {formation_error(rt):.6f} m, outcome {rt.outcome}")
    ok = worst <= 1e-9
    print(f"lockstep equals discrete to 1e-9 m: {'yes' if ok else 'NO'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
