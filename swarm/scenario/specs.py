"""The [plant], [law] and [safety] sections of a scenario (Scenario.plant, Robot.plant, Scenario.law,
Robot.law, Scenario.safety): their models, and the plant kind a section without `kind` takes from
its law. swarm.scenario.plants checks them against the laws and builds the cores and plants.

    [plant]                      # every robot's, unless a robot gives its own
    kind = "carlike"             # "unicycle" (default) | "dynamic-unicycle" | "carlike" | a plug-in
    wheelbase_m = 0.1            # carlike: l; phi_max_rad (default pi/2 - 1e-3) the steering stop
                                 # dynamic-unicycle: mass_kg, inertia_kg_m2

    [[robots]]
    id = 3
    initial = [x, y, theta, phi]                       # carlike: phi optional (0); dynamic: v, omega (0, 0)
    plant = { kind = "carlike", wheelbase_m = 0.1 }    # this robot's plant
    law = { name = "carlike-backstepping", chi = { kind = "atan", bound = 0.05 } }   # this robot's law

    [law]                        # a plug-in law: by entry point name or import path, with its Params
    name = "mypkg.laws:Consensus"
    k = 0.5

    [safety]                     # the distributed CBF filter (swarm.core.safety), kinematic unicycles
    safety_distance_m = 0.08     # d_s; sensing_radius_m R_s; gamma; lookahead_m a; neighbour_speed_m_s v_o

A name that is not a built-in law (swarm.core.laws.LAW_EQUATIONS) or plant kind is a plug-in,
found by swarm.core.registry; its other keys are its parameters, validated by its Params model.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar

from pydantic import BaseModel, ConfigDict, Discriminator, Field, PrivateAttr, Tag, ValidationError, model_validator

from swarm.core.geometry import FloatArray
from swarm.core.laws import LawConfig
from swarm.core.plant_models import CarLikePlant, DynamicUnicyclePlant, UnicyclePlant
from swarm.core.registry import (
    BoundLaw,
    PluginError,
    is_builtin_law,
    is_builtin_plant,
    law_type,
    make_law,
    plant_type,
)
from swarm.core.safety import SafetyConfig


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _validated(label: str, cls: type[Any], extra: dict[str, Any]) -> BaseModel | None:
    """A plug-in's parameters through its Params (None if it has none and none were given)."""
    params = getattr(cls, "Params", None)
    if params is None:
        if extra:
            raise PluginError(f"{label}: takes no parameters (its class has no Params), got {', '.join(extra)}")
        return None
    try:
        return params.model_validate(extra)
    except ValidationError as exc:
        what = "; ".join(f"{'.'.join(map(str, e['loc'])) or '(all)'}: {e['msg']}" for e in exc.errors())
        raise PluginError(f"{label}: invalid parameters: {what}") from None


class PluginLaw(BaseModel):
    """A plug-in law (a class following swarm.core.laws.protocol.Law) and its parameters. It
    answers what the rest of swarm asks of a LawConfig: no thesis chapter (0), nothing saturated."""

    model_config = ConfigDict(extra="allow", frozen=True)

    name: str
    _class: type[Any] = PrivateAttr()
    _params: BaseModel | None = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _resolve(self) -> PluginLaw:
        self._class = law_type(self.name)
        self._params = _validated(f"law plug-in {self.name!r}", self._class, dict(self.model_extra or {}))
        return self

    def __hash__(self) -> int:
        return hash((self.name, self.model_dump_json()))

    def bound(self) -> BoundLaw:
        """A new law object with these parameters, bound for the core."""
        return make_law(self.name, self._class, self._params)

    @property
    def params(self) -> BaseModel | None:
        return self._params

    @property
    def plants(self) -> tuple[str, ...]:
        return tuple(self._class.plants)

    @property
    def plant(self) -> str:
        return self.plants[0]

    chapter: ClassVar[int] = 0
    saturated: ClassVar[bool] = False
    tracks: ClassVar[bool] = True
    world_frame: ClassVar[bool] = True
    position_slope: ClassVar[float] = 1.0
    normaliser: ClassVar[str] = "thesis"
    alpha: ClassVar[None] = None
    beta: ClassVar[None] = None
    gamma: ClassVar[None] = None
    chi: ClassVar[None] = None

    def heading_slope(self, c_theta: FloatArray) -> FloatArray:
        return c_theta


class PluginPlant(BaseModel):
    """A plug-in plant (a model class following swarm.core.plant_models.PlantModel) and its parameters."""

    model_config = ConfigDict(extra="allow", frozen=True)

    kind: str
    _class: type[Any] = PrivateAttr()
    _params: BaseModel | None = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _resolve(self) -> PluginPlant:
        self._class = plant_type(self.kind)
        self._params = _validated(f"plant plug-in {self.kind!r}", self._class, dict(self.model_extra or {}))
        return self

    def __hash__(self) -> int:
        return hash((self.kind, self.model_dump_json()))

    @property
    def model_class(self) -> type[Any]:
        return self._class

    @property
    def params(self) -> BaseModel | None:
        return self._params


def _law_tag(v: Any) -> str:
    name = v.get("name", "tracking-coordination") if isinstance(v, dict) else getattr(v, "name", "")
    return "builtin" if is_builtin_law(str(name)) else "plugin"


def _plant_tag(v: Any) -> str:
    kind = str(v.get("kind", "unicycle") if isinstance(v, dict) else getattr(v, "kind", ""))
    return kind if is_builtin_plant(kind) else "plugin"


LawSpec = Annotated[Annotated[LawConfig, Tag("builtin")] | Annotated[PluginLaw, Tag("plugin")], Discriminator(_law_tag)]
PlantSpec = Annotated[
    Annotated[UnicyclePlant, Tag("unicycle")]
    | Annotated[DynamicUnicyclePlant, Tag("dynamic-unicycle")]
    | Annotated[CarLikePlant, Tag("carlike")]
    | Annotated[PluginPlant, Tag("plugin")],
    Discriminator(_plant_tag),
]


def plant_class(spec: BaseModel) -> type[Any]:
    """The plant model class of a [plant] section."""
    return spec.model_class if isinstance(spec, PluginPlant) else plant_type(str(getattr(spec, "kind", "")))


def plant_params(spec: BaseModel) -> BaseModel | None:
    return spec.params if isinstance(spec, PluginPlant) else spec


class SafetySpec(_Model):
    """The safety filter's parameters (swarm.core.safety.SafetyConfig), SI units."""

    safety_distance_m: float = Field(ge=0)
    sensing_radius_m: float = Field(gt=0)
    gamma: float = Field(default=0.5, gt=0, le=1)
    lookahead_m: float = Field(default=0.05, gt=0)
    neighbour_speed_m_s: float | None = Field(default=None, ge=0)

    def config(self) -> SafetyConfig:
        return SafetyConfig(
            self.safety_distance_m,
            self.sensing_radius_m,
            self.gamma,
            self.lookahead_m,
            self.neighbour_speed_m_s,
        )


def _law_plant(law: object) -> str | None:
    """The plant kind a law (a dict, a LawConfig or a PluginLaw) drives, if it can be told."""
    try:
        if isinstance(law, LawConfig | PluginLaw):
            return law.plant
        data = law if isinstance(law, dict) else {}
        name = str(data.get("name", "tracking-coordination"))
        if is_builtin_law(name):
            return LawConfig.model_validate(data).plant
        return str(law_type(name).plants[0])
    except (ValueError, TypeError, AttributeError, IndexError):
        return None


def infer_plant_kinds(data: Any) -> Any:
    """Scenario data with `kind` filled into a [plant] (or a robot's plant) that lacks it: the plant
    its law (the robot's, else the scenario's) drives."""
    if not isinstance(data, dict):
        return data
    law = data.get("law", {})
    data = dict(data)
    plant = data.get("plant")
    if isinstance(plant, dict) and "kind" not in plant and (kind := _law_plant(law)):
        data["plant"] = {"kind": kind, **plant}
    robots = data.get("robots")
    if isinstance(robots, list):
        out = []
        for r in robots:
            if isinstance(r, dict) and isinstance(r.get("plant"), dict) and "kind" not in r["plant"]:
                kind = _law_plant(r.get("law", law))
                r = {**r, "plant": {"kind": kind, **r["plant"]}} if kind else r
            out.append(r)
        data["robots"] = out
    return data


__all__ = [
    "CarLikePlant",
    "DynamicUnicyclePlant",
    "LawSpec",
    "PlantSpec",
    "PluginLaw",
    "PluginPlant",
    "SafetySpec",
    "UnicyclePlant",
    "infer_plant_kinds",
    "plant_class",
    "plant_params",
]
