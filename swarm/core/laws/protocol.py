"""The Law protocol: what a formation law is to the core, built-in or plug-in (docs/api.md, Plug-ins).

A law is an object called once per tick for the B robots of a batch that run it, vectorised
like the thesis's laws (swarm.core.laws.nominal): it gets LawInputs, the batch's own states and
errors, its neighbours' published values in K slots, the desired states and the gains, and
returns the plant's two inputs, (B,) each. Its class says which plants it drives (`plants`),
which of the fields a neighbour publishes it reads (`reads`, a subset of NEIGHBOUR_FIELDS: what
the wire state, swarm.runtime.protocol.messages.AgentState, already carries into the slots of
swarm.core.exchange.Neighbours) and validates its own parameters with a pydantic model
(`Params`). The built-in laws (swarm.core.laws.builtin) are such objects, registered in
swarm.core.registry as the plug-ins are.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, ClassVar, Protocol

from swarm.core.exchange import IntArray, Neighbours
from swarm.core.geometry import FloatArray
from swarm.core.laws.inputs import LocalGains, LocalInputs
from swarm.core.plant import ActuatorLimits

#: What a law may read of its neighbours (Neighbours' fields), and what each needs on the wire.
NEIGHBOUR_FIELDS: dict[str, str] = {
    "e": "world-frame errors e_j (B, K, 2): AgentState e_x, e_y",
    "theta_e": "heading errors theta_j^e (B, K): AgentState theta_e",
    "theta": "headings theta_j (B, K): AgentState theta",
    "error_rate": "robot-frame error rates (3.6) (B, K, 3): AgentState error_rate; needs plants with v, omega states",
    "e_rate": "world-frame error rates e_j' of the same tick (B, K, 2): AgentState e_rate, a second exchange",
}
#: What every law gets of its neighbours whatever it declares.
ALWAYS_READ = ("e", "theta_e")


@dataclass(frozen=True)
class PerRobot:
    """Per-robot values beyond the scenario's [gains] matrices, (B,) each (NaN or 0 where unused):
    c_i^z (5.35), c_i^vx, c_i^vv, c_i^omega (3.28), and the plants' wheelbase l, mass m, inertia J."""

    c_z: FloatArray
    c_vx: FloatArray
    c_vv: FloatArray
    c_omega: FloatArray
    wheelbase_m: FloatArray
    mass_kg: FloatArray
    inertia_kg_m2: FloatArray

    def rows(self, r: IntArray) -> PerRobot:
        return PerRobot(*(getattr(self, f)[r] for f in self.__dataclass_fields__))


@dataclass(frozen=True)
class LawInputs:
    """What a law gets for its B robots at t_k (all arrays (B, ...), neighbour slots (B, K, ...)).

    robots: the robots' 0-based formation indices (B,) (robot id - 1; the slots' nbrs.index are
    the same numbering); state: the full plant states (B, W), (x, y, theta) first; theta = state[:, 2]; e (B, 2),
    theta_e (B,): own errors (4.3); p_d, theta_d, v_d, omega_d: desired states (4.2), (3.4) or
    (5.3)-(5.4); dv_d, domega_d: their rates (car-likes, dynamic unicycles; zero for the others);
    nbrs: the neighbour slots (index -1 = empty slot, whose gains are zero), with only the
    optional fields the law reads (`reads`); gains: C_i^e, c_i^theta and the slots' C_ij^sigma,
    c_ij^theta from [gains] (zero on empty slots); per_robot: PerRobot; limits: the actuator
    limits the plant will apply; speed_only: the first half of a two-exchange tick (a law that
    reads e_rate returns its forward speed as u1, u2 is ignored).
    """

    t: float
    robots: IntArray
    state: FloatArray
    e: FloatArray
    theta_e: FloatArray
    p_d: FloatArray
    theta_d: FloatArray
    v_d: FloatArray
    omega_d: FloatArray
    dv_d: FloatArray | None
    domega_d: FloatArray | None
    nbrs: Neighbours
    gains: LocalGains
    per_robot: PerRobot
    limits: ActuatorLimits
    speed_only: bool = False

    @property
    def size(self) -> int:
        return int(self.state.shape[0])

    @property
    def theta(self) -> FloatArray:
        return self.state[:, 2]

    def local(self) -> LocalInputs:
        """The Chapter 4 laws' inputs (swarm.core.laws.inputs)."""
        return LocalInputs(self.theta, self.e, self.theta_e, self.v_d, self.omega_d, self.nbrs.e, self.nbrs.theta_e)

    def rows(self, r: IntArray) -> LawInputs:
        """The same inputs for rows r of the batch only."""
        n = self.nbrs
        opt = (None if a is None else a[r] for a in (n.theta, n.error_rate, n.e_rate))
        g = self.gains
        return replace(
            self,
            robots=self.robots[r],
            state=self.state[r],
            e=self.e[r],
            theta_e=self.theta_e[r],
            p_d=self.p_d[r],
            theta_d=self.theta_d[r],
            v_d=self.v_d[r],
            omega_d=self.omega_d[r],
            dv_d=None if self.dv_d is None else self.dv_d[r],
            domega_d=None if self.domega_d is None else self.domega_d[r],
            nbrs=Neighbours(n.index[r], n.e[r], n.theta_e[r], *opt),
            gains=LocalGains(g.c_e[r], g.c_theta[r], g.c_sigma[r], g.c_theta_pair[r]),
            per_robot=self.per_robot.rows(r),
        )


class Law(Protocol):
    """A formation law object (an instance of a law class; module docstring).

    Class attributes: `plants` (the plant kinds it drives, e.g. ("unicycle",)), `reads` (the
    neighbour fields it uses beyond e and theta_e, from NEIGHBOUR_FIELDS; default none) and
    `Params` (a pydantic model of its parameters; default none). The class is constructed with
    the validated Params instance (or with no argument if it has no Params).
    """

    plants: ClassVar[tuple[str, ...]]

    def __call__(self, x: LawInputs) -> tuple[FloatArray, FloatArray]:
        """The plant's two inputs (u1, u2), (B,) each: (v, omega) for a unicycle."""
        ...


def declared_reads(law_type: Any) -> tuple[str, ...]:
    """The neighbour fields a law class reads: e and theta_e, and what it declares."""
    extra = tuple(getattr(law_type, "reads", ()))
    return (*ALWAYS_READ, *(f for f in extra if f not in ALWAYS_READ))


def masked(nbrs: Neighbours, reads: tuple[str, ...]) -> Neighbours:
    """The slots with only the optional fields a law reads (the others None): a law sees what
    every mode gives it, so one that reads an undeclared field fails at the validation probe."""
    theta = nbrs.theta if "theta" in reads else None
    error_rate = nbrs.error_rate if "error_rate" in reads else None
    e_rate = nbrs.e_rate if "e_rate" in reads else None
    if theta is nbrs.theta and error_rate is nbrs.error_rate and e_rate is nbrs.e_rate:
        return nbrs
    return replace(nbrs, theta=theta, error_rate=error_rate, e_rate=e_rate)


__all__ = ["ALWAYS_READ", "NEIGHBOUR_FIELDS", "Law", "LawInputs", "PerRobot", "declared_reads", "masked"]
