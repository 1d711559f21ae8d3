"""Finding scenarios: the shipped TOML files, the generated demos, files by path, JSON from the wire.

Every way a scenario enters swarm goes through this module, so every one fails the same way: a
ScenarioError naming the source and each invalid field.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from pydantic import ValidationError

from swarm.core.registry import add_search_dir
from swarm.exceptions import ScenarioError
from swarm.scenario.demo import lattice_demo, switching_demo
from swarm.scenario.model import FixedGraph, RangeGraph, Scenario


def _invalid(source: str, exc: ValidationError) -> ScenarioError:
    lines = [f"{source}: invalid scenario:"]
    for err in exc.errors():
        where = ".".join(str(p) for p in err["loc"]) or "(top level)"
        lines.append(f"  {where}: {str(err['msg']).removeprefix('Value error, ')}")  # a validator's own words
    return ScenarioError("\n".join(lines))


def _scenario_dir() -> Path:
    return Path(__file__).parent / "scenarios"


#: Scenarios made by code rather than shipped as files (`swarm launch -n N` resizes them).
GENERATED = ("demo-switching", "demo-lattice")


def list_scenarios() -> list[str]:
    """Names of the scenarios shipped with swarm."""
    return sorted([*(p.stem for p in _scenario_dir().glob("*.toml")), *GENERATED])


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from exc
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise _invalid(source, exc) from exc


def parse_scenario_json(text: str | bytes, source: str = "<json>") -> Scenario:
    """A scenario as JSON (a file, or the supervisor's Reference on the wire)."""
    try:
        return Scenario.model_validate_json(text)
    except ValidationError as exc:
        raise _invalid(source, exc) from exc


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name (see `swarm scenarios`), or a TOML (or JSON) file by path."""
    if str(name_or_path) in GENERATED:
        return switching_demo() if str(name_or_path) == "demo-switching" else lattice_demo()
    path = Path(name_or_path)
    if not path.exists() and path.suffix != ".toml" and path.parent == Path("."):
        path = _scenario_dir() / f"{name_or_path}.toml"
        if not path.exists():
            known = ", ".join(list_scenarios())
            raise ScenarioError(f"no scenario named {name_or_path!r}; shipped scenarios: {known}; or give a path")
    if not path.exists():
        raise ScenarioError(f"scenario file {str(path)!r} does not exist")
    add_search_dir(path.parent)  # an import-path plug-in may live beside the scenario file
    if path.suffix == ".json":
        return parse_scenario_json(path.read_text(), str(path))
    return parse_scenario(path.read_text(), str(path))


def parse_graph_option(text: str) -> FixedGraph | RangeGraph:
    """--graph none|chain|ring|all-to-all|range:RADIUS[:HYSTERESIS]."""
    if text in ("none", "chain", "ring", "all-to-all"):
        return FixedGraph.model_validate({"kind": text})
    if text.startswith("range:"):
        parts = text.split(":")[1:]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            values = []
        if 1 <= len(values) <= 2 and values[0] > 0 and (len(values) == 1 or values[1] >= 0):
            return RangeGraph(radius_m=values[0], hysteresis_m=values[1] if len(values) == 2 else 0.0)
    raise ScenarioError(
        f"--graph {text!r} is not a graph; use none, chain, ring, all-to-all or range:RADIUS[:HYSTERESIS] (metres)"
    )
