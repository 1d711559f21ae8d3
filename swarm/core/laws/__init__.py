"""The formation laws, selectable by name: Chapter 4's, and Chapter 3's and Chapter 5's.

Each Chapter 4 law is a pure function of (LocalInputs, LocalGains) -> (v, omega); the same
functions serve the centralised simulator (a batch of N robots) and each distributed agent (a
batch of 1). The Chapter 3 laws (swarm.core.laws.chapter3) and the Chapter 5 laws
(swarm.core.laws.chapter5) take their own inputs. Every law reaches the cores as an object of
the Law protocol (swarm.core.laws.protocol): the thesis's are swarm.core.laws.builtin's,
registered in swarm.core.registry as plug-ins are. A LawConfig names one built-in law with the
parameters that are the law's own (its saturation functions): it is that law's Params; gains
live in the scenario's [gains], masses, inertias and wheelbases in its [plant].
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, model_validator

from swarm.core.geometry import FloatArray
from swarm.core.laws.inputs import LocalGains, LocalInputs
from swarm.core.laws.nominal import angular_synchronisation, pure_coordination, tracking_coordination
from swarm.core.laws.saturated import Normaliser, saturated, saturated_pure_coordination
from swarm.core.laws.saturation import Saturation

LawName = Literal[
    "tracking-coordination",
    "angular-synchronisation",
    "pure-coordination",
    "leader-follower",
    "saturated",
    "saturated-pure-coordination",
    "cascade-kinematic",
    "cascade-dynamic",
    "cascade-saturated",
    "carlike-backstepping",
    "carlike-pure-coordination",
]

#: The plant each law drives: Chapter 4 and (3.7), (3.38) the kinematic unicycle (4.1) = (3.1),
#: (3.28) the dynamic unicycle (3.21), Chapter 5 the car-like robot (5.1).
PlantKind = Literal["unicycle", "dynamic-unicycle", "carlike"]

#: Name -> (equations, theorem), for listings and docs.
LAW_EQUATIONS: dict[str, tuple[str, str]] = {
    "tracking-coordination": ("(4.13), (4.14)", "Theorem 4.2.1"),
    "angular-synchronisation": ("(4.13), (4.27)", "Corollary 4.2.3"),
    "pure-coordination": ("(4.33), (4.34)", "Theorem 4.2.4"),
    "leader-follower": ("(4.13), (4.14), tracking gains on the leader only", "Theorem 4.2.7"),
    "saturated": ("(4.41)-(4.43)", "Theorem 4.2.8"),
    "saturated-pure-coordination": ("(4.42), (4.43) with (4.62)", "Corollary 4.2.9"),
    "cascade-kinematic": ("(3.7)", "Theorem 3.2.1"),
    "cascade-dynamic": ("(3.22), (3.23), (3.28) on (3.21)", "Theorem 3.2.7"),
    "cascade-saturated": ("(3.38), bounds (3.52), (3.53)", "Theorem 3.2.10"),
    "carlike-backstepping": ("(5.19), (5.35), (5.36)", "Theorem 5.2.1"),
    "carlike-pure-coordination": ("(5.19), (5.35), (5.36) with c_i^e = 0", "Corollary 5.2.2"),
}

_CHAPTER: dict[str, int] = {name: (3 if name.startswith("cascade") else 5 if name.startswith("carlike") else 4)
                            for name in LAW_EQUATIONS}  # fmt: skip
#: Which saturation functions each law takes (the others must be absent).
_SATURATIONS: dict[str, tuple[str, ...]] = {
    "saturated": ("alpha", "beta"),
    "saturated-pure-coordination": ("alpha", "beta"),
    "cascade-saturated": ("alpha", "gamma"),
    "carlike-backstepping": ("chi",),
    "carlike-pure-coordination": ("chi",),
}
_EXAMPLE = {
    "alpha": 'alpha = {kind = "tanh", bound = 0.05}',
    "beta": 'beta = {kind = "tanh", bound = 0.1}',
    "gamma": 'gamma = {kind = "tanh", bound = 0.1}',
    "chi": 'chi = {kind = "atan", bound = 0.02}',
}


class LawConfig(BaseModel):
    """Which law a robot runs, with its saturation functions and the Chapter 4 normaliser.

    alpha, beta: (4.41)-(4.43); alpha, gamma: (3.38); chi: (5.19) (continuously differentiable:
    tanh or atan, since (5.35) uses chi').
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    name: LawName = "tracking-coordination"
    alpha: Saturation | None = None
    beta: Saturation | None = None
    gamma: Saturation | None = None
    chi: Saturation | None = None
    normaliser: Normaliser = "thesis"

    @model_validator(mode="after")
    def _saturations(self) -> LawConfig:
        takes = _SATURATIONS.get(self.name, ())
        missing = [k for k in takes if getattr(self, k) is None]
        if missing:
            raise ValueError(
                f"law {self.name!r} needs the saturation function{'s' if len(missing) > 1 else ''} "
                f"{' and '.join(missing)}, e.g. {'; '.join(_EXAMPLE[k] for k in missing)}"
            )
        extra = [k for k in ("alpha", "beta", "gamma", "chi") if k not in takes and getattr(self, k) is not None]
        if extra:
            uses = f"it takes only {' and '.join(takes)}" if takes else "it takes no saturation function"
            raise ValueError(f"law {self.name!r} does not use {' and '.join(extra)} ({uses}): remove it")
        if self.chi is not None and self.chi.kind == "clip":
            raise ValueError(
                f"law {self.name!r}: chi must be continuously differentiable ((5.35) uses chi'); "
                "kind 'clip' is not: use tanh or atan"
            )
        return self

    @property
    def chapter(self) -> int:
        """3, 4 or 5: the thesis chapter the law is from."""
        return _CHAPTER[self.name]

    @property
    def plant(self) -> PlantKind:
        """The plant the law drives."""
        if self.name == "cascade-dynamic":
            return "dynamic-unicycle"
        return "carlike" if self.chapter == 5 else "unicycle"

    @property
    def plants(self) -> tuple[PlantKind, ...]:
        """The plants the law drives (as a plug-in law declares them)."""
        return (self.plant,)

    @property
    def saturated(self) -> bool:
        """A Chapter 4 saturated law, (4.41)-(4.43) or (4.62)."""
        return self.name.startswith("saturated")

    @property
    def tracks(self) -> bool:
        """Whether the law uses tracking gains C_i^e."""
        return self.name not in ("pure-coordination", "saturated-pure-coordination", "carlike-pure-coordination")

    @property
    def world_frame(self) -> bool:
        """Whether the law couples world-frame errors e_j (Chapters 4 and 5; Chapter 3 couples robot-frame ones)."""
        return self.chapter != 3

    @property
    def position_slope(self) -> float:
        """d v / d xi at the origin: 1 for the nominal laws, alpha'(0) or chi'(0) for the saturated ones."""
        sat = self.alpha if self.alpha is not None else self.chi
        return sat.slope_at_zero if sat is not None else 1.0

    def heading_slope(self, c_theta: FloatArray) -> FloatArray:
        """d omega / d theta^e at the origin: c_i^theta, or beta'(0) for the Chapter 4 saturated laws."""
        return c_theta * 0 + self.beta.slope_at_zero if self.beta is not None else c_theta

    def __call__(self, x: LocalInputs, g: LocalGains) -> tuple[FloatArray, FloatArray]:
        """The Chapter 4 law on (LocalInputs, LocalGains); the other chapters' go through swarm.core.general."""
        if self.name in ("tracking-coordination", "leader-follower"):
            return tracking_coordination(x, g)
        if self.name == "angular-synchronisation":
            return angular_synchronisation(x, g)
        if self.name == "pure-coordination":
            return pure_coordination(x, g)
        if self.chapter != 4:
            raise TypeError(f"law {self.name!r} is not a Chapter 4 law; its core is swarm.core.general.GeneralCore")
        assert self.alpha is not None and self.beta is not None
        if self.name == "saturated":
            return saturated(x, g, self.alpha, self.beta, self.normaliser)
        return saturated_pure_coordination(x, g, self.alpha, self.beta, self.normaliser)


__all__ = [
    "LAW_EQUATIONS",
    "LawConfig",
    "LawName",
    "LocalGains",
    "LocalInputs",
    "Normaliser",
    "PlantKind",
    "Saturation",
    "angular_synchronisation",
    "pure_coordination",
    "saturated",
    "saturated_pure_coordination",
    "tracking_coordination",
]
