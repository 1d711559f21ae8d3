"""A plant that is not in swarm, run in every mode: `python examples/custom_plant.py`.

The plant (docs/api.md, Plug-ins): a differential-drive robot whose wheels have a speed limit and whose
motors lag the command by a first-order time constant tau. It takes the commanded body velocities
(v, omega), as a unicycle does, so the thesis's unicycle laws drive it (`drives_like`):

    wheel speeds   w_r,l = (v +- omega b / 2) / r, each clipped to [-w_max, w_max]
    references     v_ref = r (w_r + w_l) / 2,  omega_ref = r (w_r - w_l) / b
    state          x' = v cos theta,  y' = v sin theta,  theta' = omega,
                   v' = (v_ref - v) / tau,  omega' = (omega_ref - omega) / tau

with r the wheel radius and b the axle length; its state is (x, y, theta, v, omega), stepped by
RK4 (swarm.core.plant_models.rk4_step). The scenario names it by import path,
"custom_plant:DiffDrive" (this file), under the built-in law (4.13), (4.14). It runs in the
simulator, in lockstep with one process per robot and with two hosts, and in realtime; lockstep
must equal the discrete simulation to 1e-9 m in both layouts.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from swarm.core.geometry import FloatArray
from swarm.core.plant_models import rk4_step


class DiffDrive:
    """The module docstring's plant for B robots (rows of (x, y, theta, v, omega))."""

    kind: ClassVar[str] = "diff-drive"
    state: ClassVar[tuple[str, ...]] = ("x", "y", "theta", "v", "omega")
    inputs: ClassVar[tuple[str, str]] = ("v", "omega")  # the commanded body velocities
    drives_like: ClassVar[tuple[str, ...]] = ("unicycle",)  # laws for unicycles command it
    limited: ClassVar[bool] = True  # [limits], if any, clip (v, omega) before the wheels do

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid", frozen=True)

        wheel_radius_m: float = Field(0.02, gt=0)
        axle_m: float = Field(0.053, gt=0)
        wheel_max_rad_s: float = Field(30.0, gt=0)
        lag_s: float = Field(0.05, gt=0, description="the motors' time constant tau")
        substeps: int = Field(4, ge=1, description="RK4 steps per commanded period")

    def __init__(self, params: Params) -> None:
        self.p = params

    def references(self, v: FloatArray, omega: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(v_ref, omega_ref) after the wheel-speed limits."""
        p = self.p
        half = 0.5 * omega * p.axle_m
        right = np.clip((v + half) / p.wheel_radius_m, -p.wheel_max_rad_s, p.wheel_max_rad_s)
        left = np.clip((v - half) / p.wheel_radius_m, -p.wheel_max_rad_s, p.wheel_max_rad_s)
        return p.wheel_radius_m * (right + left) / 2, p.wheel_radius_m * (right - left) / p.axle_m

    def _lagged(self, state: FloatArray, v_ref: FloatArray, w_ref: FloatArray) -> FloatArray:
        th, v, w = state[:, 2], state[:, 3], state[:, 4]
        lag = self.p.lag_s
        return np.stack((v * np.cos(th), v * np.sin(th), w, (v_ref - v) / lag, (w_ref - w) / lag), axis=-1)

    def rate(self, state: FloatArray, u1: FloatArray, u2: FloatArray) -> FloatArray:
        return self._lagged(state, *self.references(np.asarray(u1, dtype=float), np.asarray(u2, dtype=float)))

    def step(self, state: FloatArray, u1: FloatArray, u2: FloatArray, dt: float) -> FloatArray:
        refs = self.references(np.asarray(u1, dtype=float), np.asarray(u2, dtype=float))  # held over dt
        nxt = rk4_step(self._lagged, state, *refs, dt, self.p.substeps)
        nxt[:, 2] = np.arctan2(np.sin(nxt[:, 2]), np.cos(nxt[:, 2]))  # headings kept in (-pi, pi]
        return nxt


PLANT = {"kind": "custom_plant:DiffDrive", "wheel_max_rad_s": 40.0, "lag_s": 0.05}


def scenario():  # type: ignore[no-untyped-def]
    """thesis-4.3.1's circle and triangle on differential drives under (4.13), (4.14), 4 s at 5 ms."""
    import swarm

    base = swarm.load_scenario("thesis-4.3.1")
    robots = [
        {"id": 1, "initial": [0.9, 0.0, 1.3]},
        {"id": 2, "initial": [0.5, 1.0, 1.8]},
        {"id": 3, "initial": [-0.1, 0.3, 1.4]},
    ]
    gains = {"c_e": [4.0, 10.0], "c_theta": 1.0, "c_sigma": [2.0, 2.0]}
    graph = {"kind": "chain"}
    return swarm.load_scenario(
        base,
        name="custom-plant",
        plant=PLANT,
        robots=robots,
        gains=gains,
        graph=graph,
        duration_s=4.0,
        dt_s=0.005,
        perturbations=[],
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
