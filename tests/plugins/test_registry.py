"""The registry (swarm/core/registry.py): built-in laws and plants by name, plug-ins by import path
and by entry point, one path for both; what a class must declare, refused in one line."""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

import pytest

import swarm
from swarm.core import registry
from swarm.core.laws import LAW_EQUATIONS, LawConfig
from swarm.core.laws.builtin import CarLike, CascadeDynamic, Chapter4
from swarm.core.plant_models import CarLike as CarLikeModel
from swarm.core.plant_models import Unicycle
from swarm.core.registry import PluginError, law_type, plant_type
from swarm.scenario.specs import PluginLaw

from . import sample_plugins

FOLLOW = "tests.plugins.sample_plugins:Follow"


def test_every_built_in_law_and_plant_resolves_through_the_registry() -> None:
    assert set(LAW_EQUATIONS) <= set(registry._LAWS)
    assert law_type("tracking-coordination") is Chapter4
    assert law_type("cascade-dynamic") is CascadeDynamic
    assert law_type("carlike-pure-coordination") is CarLike
    assert plant_type("unicycle") is Unicycle and plant_type("carlike") is CarLikeModel
    bound = registry.bind_law(LawConfig(name="carlike-backstepping", chi={"kind": "atan", "bound": 0.02}))
    assert bound.reads == ("e", "theta_e", "e_rate") and bound.plants == ("carlike",) and bound.builtin


def test_an_import_path_resolves_to_its_class_and_its_params_are_validated() -> None:
    assert law_type(FOLLOW) is sample_plugins.Follow
    spec = PluginLaw.model_validate({"name": FOLLOW, "k": 2.5})
    assert spec.params == sample_plugins.Follow.Params(k=2.5) and spec.plants == ("unicycle",)
    assert spec.bound().impl.p.k == 2.5
    with pytest.raises(
        ValueError, match=r"law plug-in '.*Follow': invalid parameters: k: Input should be greater than 0"
    ):
        PluginLaw.model_validate({"name": FOLLOW, "k": -1.0})
    with pytest.raises(ValueError, match=r"invalid parameters: speed: Extra inputs are not permitted"):
        PluginLaw.model_validate({"name": FOLLOW, "speed": 1.0})


def test_an_entry_point_resolves_by_its_name(monkeypatch: pytest.MonkeyPatch) -> None:
    eps = metadata.EntryPoints(
        [
            metadata.EntryPoint("follow", FOLLOW, registry.LAW_GROUP),
            metadata.EntryPoint("point", "tests.plugins.sample_plugins:Point", registry.PLANT_GROUP),
        ]
    )
    monkeypatch.setattr(metadata, "entry_points", lambda group: eps.select(group=group))  # registry's, too
    assert law_type("follow") is sample_plugins.Follow
    assert plant_type("point") is sample_plugins.Point
    assert registry.entry_point_names(registry.LAW_GROUP) == ["follow"]
    with pytest.raises(
        PluginError,
        match=r"law 'folow' is neither built in \(.*tracking-coordination.*\) nor an installed plug-in "
        r"\(entry points in group 'swarm.laws': follow\)",
    ):
        law_type("folow")


def test_a_registered_class_resolves_by_its_name_and_a_scenario_can_name_it() -> None:
    registry.register_law("test-follow", sample_plugins.Follow)
    s = swarm.load_scenario("thesis-4.4", law={"name": "test-follow", "k": 1.5}, duration_s=1.0)
    assert isinstance(s.law, PluginLaw) and s.law.params.k == 1.5  # type: ignore[union-attr]
    assert swarm.simulate(s).e.shape == (51, 4, 2)


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("tests.plugins.sample_plugins:Nothing", r"module 'tests.plugins.sample_plugins' has no attribute 'Nothing'"),
        ("tests.plugins.sample_plugins:np", r"not a class"),
        ("tests.plugins.no_such_module:Law", r"cannot import 'tests.plugins.no_such_module'"),
        ("tests.plugins.sample_plugins:NoCall", r"NoCall has no __call__\(self, x: LawInputs\) method"),
        ("tests.plugins.sample_plugins:ReadsSpeed", r"reads 'v', which the neighbours do not publish"),
        ("tests.plugins.sample_plugins:Point", r"has no __call__"),
    ],
)
def test_what_a_law_class_gets_wrong_is_said_in_one_line(name: str, message: str) -> None:
    with pytest.raises(PluginError, match=message) as info:
        law_type(name)
    assert "\n" not in str(info.value) and repr(name) in str(info.value)


def test_a_plant_class_must_step_and_rate_a_state_that_starts_with_the_pose() -> None:
    with pytest.raises(
        PluginError, match=r"plant plug-in '.*PointNoRate': PointNoRate has no rate\(self, state, u1, u2\) method"
    ):
        plant_type("tests.plugins.sample_plugins:PointNoRate")
    with pytest.raises(PluginError, match=r"has no step"):
        plant_type("tests.plugins.sample_plugins:Follow")


def test_a_module_beside_the_scenario_file_is_found_and_named_for_child_processes(tmp_path: Path) -> None:
    (tmp_path / "beside_scenario_law.py").write_text("from tests.plugins.sample_plugins import Follow as Law\n")
    text = Path(swarm.__file__).parent.joinpath("scenario", "scenarios", "thesis-4.4.toml").read_text()
    text = text.replace('name = "saturated"', 'name = "beside_scenario_law:Law"\nk = 2.0', 1)
    text = "\n".join(line for line in text.splitlines() if not line.startswith(("alpha", "beta")))
    (tmp_path / "s.toml").write_text(text)
    s = swarm.load_scenario(tmp_path / "s.toml")
    assert isinstance(s.law, PluginLaw) and s.law.name == "beside_scenario_law:Law"
    assert str(tmp_path.resolve()) in registry.plugin_roots()
