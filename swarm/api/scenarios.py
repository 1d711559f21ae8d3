"""`swarm.load_scenario`: a scenario by name or path, with fields overridden and validated again."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from swarm.exceptions import ScenarioError
from swarm.scenario import Scenario, parse_graph_option

#: Overrides that are not fields of the scenario.
RESIZE = "n"


def load_scenario(name_or_path: str | Path | Scenario, /, **overrides: Any) -> Scenario:
    """A shipped scenario by name (see `swarm scenarios`), a TOML or JSON file by path, or a
    Scenario as it is, with `overrides` of its fields (swarm/scenario/model.py's Scenario), e.g.
    ``duration_s=5.0, dt_s=0.001``. ``graph`` may be given as the CLI's --graph text
    ("range:2.5"), ``law`` as a law name (the CLI's --law: the scenario's controllers file gives
    that law's parameters, as ``swarm compare`` runs it) and ``n`` resizes a generated demo.

    Raises ScenarioError in one line: the unknown field, or each invalid value and what it must be.
    """
    from swarm.settings import scenario_named

    n = overrides.pop(RESIZE, None)
    if isinstance(name_or_path, Scenario):
        if n is not None:
            raise ScenarioError(f"n={n}: a Scenario object cannot be resized; give a demo's name with n")
        s = name_or_path
    else:
        s = scenario_named(str(name_or_path), n)
    unknown = sorted(set(overrides) - set(Scenario.model_fields))
    if unknown:
        fields = ", ".join([*Scenario.model_fields, RESIZE])
        raise ScenarioError(f"scenario {s.name!r} has no field {', '.join(unknown)}; its fields: {fields}")
    changes = dict(overrides)
    if isinstance(changes.get("graph"), str):
        changes["graph"] = parse_graph_option(changes["graph"])
    if isinstance(changes.get("law"), str):
        s, changes["law"] = _with_law(s, changes["law"])
    if not changes:
        return s
    try:
        return s.replace(**changes)
    except ValidationError as exc:
        raise ScenarioError(f"scenario {s.name!r} with {_shown(overrides)}: {_wrong(exc)}") from None


def _with_law(s: Scenario, name: str) -> tuple[Scenario, dict[str, Any]]:
    """The scenario under law `name` as the CLI's --law makes it (swarm.settings.Settings.run_scenario)."""
    from swarm.settings import SettingsError, with_controller

    if name != s.law.name:
        try:
            s = with_controller(s, name)
        except SettingsError as exc:
            raise ScenarioError(str(exc)) from None
    law = s.law.model_dump()
    if name != law["name"]:  # no controllers entry for it
        law["name"] = name
        if not name.startswith("saturated"):
            law["alpha"] = law["beta"] = None
    return s, law


def _shown(changes: dict[str, Any]) -> str:
    def value(v: Any) -> str:
        return type(v).__name__ if isinstance(v, BaseModel | dict | list) else repr(v)

    return ", ".join(f"{k}={value(v)}" for k, v in changes.items())


def _wrong(exc: ValidationError) -> str:
    """Each invalid value of a scenario, with what it must be, on one line."""
    parts = []
    for err in exc.errors():
        where = ".".join(str(p) for p in err["loc"]) or "(top level)"
        msg = str(err["msg"]).removeprefix("Value error, ")
        if msg.startswith("Input should be "):
            msg = "must be " + msg.removeprefix("Input should be ")
        parts.append(f"{where}: {msg}")
    return "; ".join(parts)
