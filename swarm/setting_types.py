"""The value types of the settings' fields (seconds, metres, robot ids, poses, ...), each with what
it accepts in words (Allowed, for swarm.settings' one-line errors), and the parsers of their text
forms (flags and SWARM_* variables are text); a field's flag and variable, and the one-line
explanation of a bad value."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import BeforeValidator, Field, ValidationError
from pydantic.fields import FieldInfo

from swarm.exceptions import ScenarioError
from swarm.runtime.protocol.keys import check_formation
from swarm.scenario import parse_graph_option

ENV_PREFIX = "SWARM_"


@dataclass(frozen=True)
class Allowed:
    """What a field accepts, in words, for the error message."""

    text: str


Seconds = Annotated[float, Field(gt=0, allow_inf_nan=False), Allowed("a positive, finite number of seconds")]
Metres = Annotated[float, Field(gt=0, allow_inf_nan=False), Allowed("a positive, finite number of metres")]
Finite = Annotated[float, Field(allow_inf_nan=False), Allowed("a finite number")]
RobotId = Annotated[int, Field(ge=1), Allowed("a robot id (a whole number from 1)")]
Port = Annotated[int, Field(ge=1, le=65535), Allowed("a port number 1..65535")]
Phase = Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False), Allowed("a fraction of the period, 0 <= phase < 1")]
Mode = Literal["lockstep", "realtime"]


def words(v: Any) -> Any:
    """'a,b c' (environment) or ['a,b', 'c'] (flags) -> ('a', 'b', 'c')."""
    items = [v] if isinstance(v, str) else v
    return tuple(w for i in items for w in str(i).replace(",", " ").split()) if isinstance(items, list | tuple) else v


def graph_option(v: str) -> str:
    try:
        parse_graph_option(v)
    except ScenarioError:
        raise ValueError("must be none, chain, ring, all-to-all or range:RADIUS[:HYSTERESIS] (metres)") from None
    return v


def formation_name(v: str) -> str:
    try:
        return check_formation(v)
    except ValueError:
        raise ValueError("must use only letters, digits, '_', '-' and '.'") from None


def parse_ids(text: str) -> tuple[int, ...]:
    """'1-3,7,9-10' -> (1, 2, 3, 7, 9, 10)."""
    ids: list[int] = []
    try:
        for part in (p.strip() for p in text.split(",")):
            if "-" in part:
                a, b = (int(v) for v in part.split("-", 1))
                if b < a:
                    raise ValueError
                ids.extend(range(a, b + 1))
            elif part:
                ids.append(int(part))
    except ValueError:
        raise ValueError("must be ids and ranges like 1-50 or 1-3,7") from None
    if len(set(ids)) != len(ids):
        raise ValueError("names a robot twice")
    return tuple(ids)


def from_text(parse: Any) -> BeforeValidator:
    return BeforeValidator(lambda v: parse(v) if isinstance(v, str) else v)


Words = Annotated[tuple[str, ...], BeforeValidator(words)]
Pose = Annotated[tuple[Finite, Finite, Finite], from_text(lambda v: v.split(",")), Allowed("x,y,theta: 3 numbers")]


def flag_of(name: str) -> str:
    return "SCENARIO" if name == "scenario" else f"-{name}" if len(name) == 1 else "--" + name.replace("_", "-")


def env_of(name: str) -> str:
    return ENV_PREFIX + name.upper()


def explain(exc: ValidationError, flags: Mapping[str, Any], fields: Mapping[str, FieldInfo]) -> str:
    """One line: each bad value (of a model with these fields), where it came from, and what is allowed."""
    env = {k.upper(): v for k, v in os.environ.items()}
    parts = []
    for err in exc.errors():
        name = str(err["loc"][0]) if err["loc"] else ""
        field = fields.get(name)
        if name in flags:
            raw = flags[name]
            shown = " ".join(map(str, raw)) if isinstance(raw, list | tuple) else str(raw)
            where = f"{flag_of(name)} {shown}" if name != "scenario" else f"SCENARIO {shown!r}"
        elif env_of(name) in env:
            where = f"{env_of(name)}={env[env_of(name)]!r}"
        else:
            where = f"{name} = {err.get('input')!r} (the scenario's)"
        parts.append(f"{where} is not valid: {_allowed(err, field)}")
    return "; ".join(parts)


def _allowed(err: Any, field: FieldInfo | None) -> str:
    if err["type"] == "value_error":
        return str(err["ctx"]["error"])
    for annotation in _annotations(field):
        if isinstance(annotation, Allowed):
            return f"must be {annotation.text}"
    msg = str(err["msg"])
    return "must be " + msg.removeprefix("Input should be ") if msg.startswith("Input should be ") else msg


def _annotations(field: FieldInfo | None) -> list[Any]:
    """The metadata of a field and of the Annotated types inside its (optional) type."""
    if field is None:
        return []
    found = list(field.metadata)
    for arg in getattr(field.annotation, "__args__", ()):
        found += list(getattr(arg, "__metadata__", ()))
    return found
