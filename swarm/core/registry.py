"""The one registry of laws and plants: the built-in ones and the plug-ins, found the same way.

A name resolves, in order, to: a registered class (the built-ins register here at import, with
`register_law` / `register_plant`, as a program's own plug-ins may), an import path
"package.module:Class", or an entry point of an installed package in the group `swarm.laws` /
`swarm.plants` (importlib.metadata). A class is checked once, when it is first resolved: its
declarations (plants, reads, Params; state, inputs, step, rate) must be there and say what the
core can honour. Every failure is a PluginError (a ScenarioError: exit code 2 at the CLI) in
one line naming the plug-in and the problem.

An import path whose module is not importable is looked for in the folders `add_search_dir`
was given (the folder of each scenario file loaded); the folders that made plug-ins importable
are `plugin_roots()`, which the launcher puts on its children's PYTHONPATH.
"""

from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from swarm.core.laws import LawConfig
from swarm.core.laws.builtin import BUILTIN_LAWS
from swarm.core.laws.protocol import NEIGHBOUR_FIELDS, declared_reads
from swarm.core.plant_models import BUILTIN_PLANTS
from swarm.exceptions import ScenarioError

LAW_GROUP, PLANT_GROUP = "swarm.laws", "swarm.plants"
_LAWS: dict[str, type[Any]] = {}
_PLANTS: dict[str, type[Any]] = {}
_SEARCH: list[Path] = []
_ROOTS: list[str] = []
_CHECKED: set[tuple[str, str, type[Any]]] = set()  # (law | plant, name, class) checked already


class PluginError(ScenarioError):
    """A law or plant that cannot be used: not found, not importable, or not following its protocol."""


@dataclass(frozen=True, eq=False)
class BoundLaw:
    """A law object ready for the core: its name (as the scenario gives it), the object, the
    neighbour fields it reads (e, theta_e and its declared `reads`) and the plants it drives."""

    name: str
    impl: Any
    reads: tuple[str, ...]
    plants: tuple[str, ...]

    @property
    def builtin(self) -> bool:
        return is_builtin_law(self.name)


def make_law(name: str, law_class: type[Any], params: BaseModel | None) -> BoundLaw:
    """An instance of `law_class` (with its validated Params, if it has any), bound."""
    try:
        impl = law_class(params) if params is not None else law_class()
    except Exception as exc:  # the plug-in's own constructor failed
        raise PluginError(
            f"law plug-in {name!r}: {law_class.__name__}(...) failed: {type(exc).__name__}: {exc}"
        ) from exc
    return BoundLaw(name, impl, declared_reads(law_class), tuple(law_class.plants))


def bind_law(law: LawConfig | BoundLaw) -> BoundLaw:
    """A built-in law's LawConfig as a BoundLaw (a BoundLaw as it is)."""
    if isinstance(law, BoundLaw):
        return law
    return make_law(law.name, law_type(law.name), law)


def register_law(name: str, law_type: type[Any]) -> None:
    """Make `name` resolve to the law class `law_type` (checked now)."""
    _check_law(name, law_type)
    _LAWS[name] = law_type


def register_plant(kind: str, plant_type: type[Any]) -> None:
    """Make `kind` resolve to the plant model class `plant_type` (checked now)."""
    _check_plant(kind, plant_type)
    _PLANTS[kind] = plant_type


def is_builtin_law(name: str) -> bool:
    return name in BUILTIN_LAWS


def is_builtin_plant(kind: str) -> bool:
    return kind in BUILTIN_PLANTS


def law_type(name: str) -> type[Any]:
    """The law class `name` names (module docstring), checked."""
    cls = _LAWS.get(name) or _find("law", name, LAW_GROUP)
    _check_law(name, cls)
    return cls


def plant_type(kind: str) -> type[Any]:
    """The plant model class `kind` names (module docstring), checked."""
    cls = _PLANTS.get(kind) or _find("plant", kind, PLANT_GROUP)
    _check_plant(kind, cls)
    return cls


def add_search_dir(folder: str | Path) -> None:
    """A folder to look for import-path plug-ins in (the scenario file's), after sys.path."""
    p = Path(folder).resolve()
    if p not in _SEARCH:
        _SEARCH.append(p)


def plugin_roots() -> list[str]:
    """The folders added to sys.path to import plug-ins (for child processes' PYTHONPATH)."""
    return list(_ROOTS)


def entry_point_names(group: str) -> list[str]:
    return sorted(ep.name for ep in metadata.entry_points(group=group))


def _find(what: str, name: str, group: str) -> type[Any]:
    label = f"{what} plug-in {name!r}"
    if ":" in name:
        module, _, attr = name.partition(":")
        mod = _import(label, module)
        obj = mod
        for part in attr.split("."):
            if not hasattr(obj, part):
                raise PluginError(f"{label}: module {module!r} has no attribute {attr!r}")
            obj = getattr(obj, part)
        return _as_class(label, obj)
    found = [ep for ep in metadata.entry_points(group=group) if ep.name == name]
    if not found:
        builtin = sorted(BUILTIN_LAWS if what == "law" else BUILTIN_PLANTS)
        installed = entry_point_names(group)
        raise PluginError(
            f"{what} {name!r} is neither built in ({', '.join(builtin)}) nor an installed plug-in "
            f"(entry points in group {group!r}: {', '.join(installed) or 'none'}); name a plug-in by its "
            f"entry point or as 'package.module:Class'"
        )
    try:
        obj = found[0].load()
    except Exception as exc:  # an entry point's module that fails to import, whatever the reason
        raise PluginError(f"{label} (entry point {found[0].value!r}): {type(exc).__name__}: {exc}") from exc
    return _as_class(label, obj)


def _import(label: str, module: str) -> Any:
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        top = module.split(".")[0]
        if exc.name != top and not str(exc.name).startswith(top + "."):
            raise PluginError(f"{label}: importing {module!r} failed: {exc}") from exc
        for folder in _SEARCH:
            if (folder / f"{top}.py").exists() or (folder / top).is_dir():
                sys.path.append(str(folder))
                _ROOTS.append(str(folder))
                return _import(label, module)
        where = ", ".join(str(f) for f in _SEARCH) or "none"
        raise PluginError(
            f"{label}: cannot import {module!r} ({exc}); put it on PYTHONPATH, install its package, "
            f"or next to the scenario file (searched also: {where})"
        ) from exc
    except Exception as exc:  # the module's own code failed
        raise PluginError(f"{label}: importing {module!r} failed: {type(exc).__name__}: {exc}") from exc
    finally:
        _note_root(module)


def _note_root(module: str) -> None:
    """The sys.path folder `module` came from, if it is not the interpreter's own (for children)."""
    mod = sys.modules.get(module)
    file = getattr(mod, "__file__", None)
    if file is None:
        return
    root = Path(file).resolve().parent
    for _ in range(module.count(".") + (1 if Path(file).name == "__init__.py" else 0)):
        root = root.parent
    text = str(root)
    if text not in _ROOTS and not any(text == str(Path(p).resolve()) for p in sys.path[1:] if p):
        _ROOTS.append(text)


def _as_class(label: str, obj: Any) -> type[Any]:
    if not isinstance(obj, type):
        raise PluginError(f"{label}: names {obj!r}, not a class (a law or plant is a class; docs/api.md, Plug-ins)")
    return obj


def _params(label: str, cls: type[Any]) -> None:
    params = getattr(cls, "Params", None)
    if params is not None and not (isinstance(params, type) and issubclass(params, BaseModel)):
        raise PluginError(f"{label}: Params must be a pydantic BaseModel subclass, got {params!r}")


def _check_law(name: str, cls: type[Any]) -> None:
    if ("law", name, cls) in _CHECKED:
        return
    label = f"law plug-in {name!r}"
    if "__call__" not in dir(cls):
        raise PluginError(f"{label}: {cls.__name__} has no __call__(self, x: LawInputs) method returning (u1, u2)")
    plants = getattr(cls, "plants", None)
    if not isinstance(plants, tuple | list) or not plants or not all(isinstance(p, str) for p in plants):
        raise PluginError(f"{label}: {cls.__name__}.plants must name the plant kinds it drives, e.g. ('unicycle',)")
    reads = getattr(cls, "reads", ())
    bad = [f for f in reads if f not in NEIGHBOUR_FIELDS]
    if bad:
        raise PluginError(
            f"{label}: reads {', '.join(map(repr, bad))}, which the neighbours do not publish into the slots; "
            f"a law may read {', '.join(NEIGHBOUR_FIELDS)}"
        )
    _params(label, cls)
    _CHECKED.add(("law", name, cls))


def _check_plant(kind: str, cls: type[Any]) -> None:
    if ("plant", kind, cls) in _CHECKED:
        return
    label = f"plant plug-in {kind!r}"
    for method in ("step", "rate"):
        if not callable(getattr(cls, method, None)):
            raise PluginError(
                f"{label}: {cls.__name__} has no {method}(self, state, u1, u2{', dt' * (method == 'step')}) method"
            )
    state = getattr(cls, "state", None)
    if not isinstance(state, tuple | list) or len(state) < 3 or tuple(state[:3]) != ("x", "y", "theta"):
        raise PluginError(
            f"{label}: {cls.__name__}.state must name the state's columns, ('x', 'y', 'theta', ...) first"
        )
    _params(label, cls)
    _CHECKED.add(("plant", kind, cls))


for _name, _cls in BUILTIN_LAWS.items():
    register_law(_name, _cls)
for _kind, _pcls in BUILTIN_PLANTS.items():
    register_plant(_kind, _pcls)

__all__ = [
    "LAW_GROUP",
    "PLANT_GROUP",
    "BoundLaw",
    "PluginError",
    "add_search_dir",
    "bind_law",
    "entry_point_names",
    "is_builtin_law",
    "is_builtin_plant",
    "law_type",
    "make_law",
    "plant_type",
    "plugin_roots",
    "register_law",
    "register_plant",
]
