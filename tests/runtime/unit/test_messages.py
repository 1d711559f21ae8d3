"""The wire decoder: every class of bad input is dropped under its own counter, good messages round-trip.

Counter names (Dropped.reason): "malformed" (garbage, truncated, not this message's map, missing
or mistyped fields), "version" (another schema), "non_finite" (NaN or infinity anywhere).
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import msgspec
import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm.bench.common import sample_state
from swarm.runtime.protocol.messages import (
    SCHEMA,
    AgentState,
    Clock,
    Control,
    Decoder,
    Dropped,
    Event,
    Finite,
    Metrics,
    Perturb,
    PerturbAck,
    Reference,
    StateLog,
    Tick,
    encode,
)

#: One message of every type, (nearly) every field set away from its default.
GOOD: dict[type[msgspec.Struct], msgspec.Struct] = {
    AgentState: sample_state(
        ref_revision=2, deadline_misses=1, dropped={"malformed": 3}, degree_exceeded=4, cell=[0, -1]
    ),
    Reference: Reference(revision=3, scenario_json='{"name": "x"}', mode="realtime", period_s=0.02, alive=[1, 2]),
    Tick: Tick(k=5, t=0.01, perturbations=[(2, 0.1, -0.1)], ref_revision=1, last=9, later=[(7, 3, 0.2, 0.0)]),
    StateLog: StateLog(agent=3, states=[b"\x80", b"\x81"]),
    Clock: Clock(seq=9, t=1.5, ref_revision=1),
    Control: Control(command="stop", reason="duration reached"),
    Perturb: Perturb(agent=2, dx=0.1, dy=-0.1, t_apply=3.0),
    PerturbAck: PerturbAck(agent=2, applied=True, t=3.0, tick=150, x=1.0, y=2.0, error=""),
    Metrics: Metrics(
        t=1.0,
        tick=50,
        alive=[1, 2],
        I=0.1,
        V=0.2,
        components=1,
        edges=[(1, 2)],
        e_norm={"1": 0.1},
        loop_period_s={"1": 0.02},
        deadline_misses={"1": 0},
        nbr_age_max_s={"1": 0.02},
        dropped={"version": 1},
        progress=0.5,
        mode="realtime",
    ),
    Event: Event(t=2.0, kind="run-started", agents=[1, 3], detail={"dt_s": 0.02, "nested": [1.0, {"a": 2.5}]}),
}
KINDS = list(GOOD)
ids = [k.__name__ for k in KINDS]

#: Where a non-finite number can hide in each type, as (field, value carrying `bad`).
#: PerturbAck is absent on purpose: NaN is its "not applied" default for t, x and y.
NON_FINITE_SLOTS: dict[type[msgspec.Struct], list[tuple[str, Any]]] = {
    AgentState: [
        (f.name, None if f.type == Finite else lambda bad: [0.1, bad])
        for f in msgspec.structs.fields(AgentState)
        if f.type in (Finite, list[Finite])
    ],
    Reference: [("period_s", None), ("resume", lambda bad: [(1, 0.1, 0.2, 0.3, 1.0), (2, 0.1, bad, 0.3, 1.0)])],
    Tick: [
        ("t", None),
        ("perturbations", lambda bad: [(2, 0.1, 0.0), (3, bad, 0.0)]),
        ("later", lambda bad: [(6, 2, 0.1, 0.0), (7, 3, 0.0, bad)]),
    ],
    Clock: [("t", None)],
    Perturb: [("dx", None), ("dy", None), ("t_apply", None)],
    Metrics: [("t", None), ("I", None), ("V", None), ("progress", None), ("min_distance_m", None)]
    + [(f, lambda bad: {"1": 0.1, "2": bad}) for f in ("e_norm", "loop_period_s", "nbr_age_max_s")],
    Event: [("t", None), ("detail", lambda bad: {"x": bad}), ("detail", lambda bad: {"x": [1.0, {"y": bad}]})],
}
SLOTS = [(k, f, make) for k, slots in NON_FINITE_SLOTS.items() for f, make in slots]


def as_map(msg: msgspec.Struct) -> dict[str, Any]:
    return msgspec.structs.asdict(msg)


def packed(fields: dict[str, Any]) -> bytes:
    return msgspec.msgpack.encode(fields)


def reason(kind: type[msgspec.Struct], payload: bytes) -> str:
    with pytest.raises(Dropped) as info:
        Decoder(kind).decode(payload)
    return info.value.reason


@pytest.mark.parametrize("kind", KINDS, ids=ids)
def test_a_good_message_round_trips(kind: type[msgspec.Struct]) -> None:
    msg = Decoder(kind).decode(encode(GOOD[kind]))
    assert type(msg) is kind
    assert msg == GOOD[kind]
    assert msg.schema == SCHEMA


@pytest.mark.parametrize("kind", KINDS, ids=ids)
@pytest.mark.parametrize(
    "payload",
    [b"", b"\x00garbage\xff\xfe not msgpack", b"\xc1", b"\xff" * 16, "é".encode()],
    ids=["empty", "text", "reserved-byte", "ff", "utf8"],
)
def test_garbage_is_malformed(kind: type[msgspec.Struct], payload: bytes) -> None:
    assert reason(kind, payload) == "malformed"


@pytest.mark.parametrize("kind", KINDS, ids=ids)
def test_every_truncation_is_malformed(kind: type[msgspec.Struct]) -> None:
    payload = encode(GOOD[kind])
    assert Counter(reason(kind, payload[:n]) for n in range(len(payload))) == {"malformed": len(payload)}


@pytest.mark.parametrize("kind", KINDS, ids=ids)
@pytest.mark.parametrize(
    "other",
    [{}, {"hello": "world"}, [1, 2, 3], 42, "AgentState", None, {"schema": SCHEMA}],
    ids=["empty-map", "foreign-map", "array", "int", "str", "nil", "schema-only"],
)
def test_other_msgpack_values_are_malformed(kind: type[msgspec.Struct], other: Any) -> None:
    assert reason(kind, packed(other)) == "malformed"


def _fits(source: type[msgspec.Struct], target: type[msgspec.Struct]) -> bool:
    """Whether source's payload carries every field target requires (messages carry no type tag)."""
    have = {f.name for f in msgspec.structs.fields(source)}
    return all(f.name in have for f in msgspec.structs.fields(target) if f.required)


@pytest.mark.parametrize("kind", KINDS, ids=ids)
@pytest.mark.parametrize("source", KINDS, ids=ids)
def test_another_message_type_is_malformed_unless_it_carries_every_required_field(
    kind: type[msgspec.Struct], source: type[msgspec.Struct]
) -> None:
    if source is kind:
        return
    payload = encode(GOOD[source])
    if _fits(source, kind):
        # Keys, not payloads, tell message types apart: e.g. an AgentState read as a Clock.
        assert type(Decoder(kind).decode(payload)) is kind
    else:
        assert reason(kind, payload) == "malformed"


def test_the_only_payloads_that_pass_as_another_type_are_known() -> None:
    fits = {(s.__name__, k.__name__) for s in KINDS for k in KINDS if s is not k and _fits(s, k)}
    assert fits == {("AgentState", "Clock")}


@pytest.mark.parametrize("kind", KINDS, ids=ids)
@pytest.mark.parametrize("schema", [0, 2, 99, -1, 2**40, "1", 1.5])
def test_another_schema_version_is_version(kind: type[msgspec.Struct], schema: Any) -> None:
    assert reason(kind, packed(as_map(GOOD[kind]) | {"schema": schema})) == "version"


@pytest.mark.parametrize(
    ("kind", "field"),
    [(k, f.name) for k in KINDS for f in msgspec.structs.fields(k) if f.required],
    ids=lambda v: v.__name__ if isinstance(v, type) else v,
)
def test_a_missing_field_is_malformed(kind: type[msgspec.Struct], field: str) -> None:
    fields = as_map(GOOD[kind])
    del fields[field]
    assert reason(kind, packed(fields)) == "malformed"


@pytest.mark.parametrize("kind", KINDS, ids=ids)
def test_a_mistyped_field_is_malformed(kind: type[msgspec.Struct]) -> None:
    for f in msgspec.structs.fields(kind):
        if f.name == "schema":
            continue
        wrong: Any = "text" if f.type is not str else 12
        assert reason(kind, packed(as_map(GOOD[kind]) | {f.name: wrong})) == "malformed", f.name


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize(("kind", "field", "make"), SLOTS, ids=[f"{k.__name__}.{f}" for k, f, _ in SLOTS])
def test_non_finite_numbers_are_non_finite(kind: type[msgspec.Struct], field: str, make: Any, bad: float) -> None:
    value = bad if make is None else make(bad)
    assert reason(kind, packed(as_map(GOOD[kind]) | {field: value})) == "non_finite"


def test_every_float_field_is_covered_by_the_non_finite_cases() -> None:
    """A new float-carrying field must be added to NON_FINITE_SLOTS, or it goes untested."""
    for kind in KINDS:
        if kind is PerturbAck:
            continue
        carries = {f.name for f in msgspec.structs.fields(kind) if "float" in str(f.type) or "Any" in str(f.type)}
        covered = {f for f, _ in NON_FINITE_SLOTS[kind]} if kind in NON_FINITE_SLOTS else set()
        assert covered == carries, kind.__name__
    assert len(NON_FINITE_SLOTS[AgentState]) == 20  # every Finite field of AgentState, each on its own


def test_a_state_leaves_its_defaults_out_but_never_its_schema() -> None:
    bare = AgentState(agent=2, seq=1, tick=0, t=0.0, x=0.0, y=0.0, theta=0.0, e_x=0.0, e_y=0.0, theta_e=0.0)
    sent = msgspec.msgpack.decode(encode(bare))
    assert sent["schema"] == SCHEMA and "extra" not in sent and "mode" not in sent
    assert Decoder(AgentState).decode(encode(bare)) == bare
    assert len(encode(bare)) < len(msgspec.msgpack.encode(as_map(bare)))


def test_a_later_schemas_state_without_its_defaults_is_still_version() -> None:
    fields = {k: v for k, v in as_map(GOOD[AgentState]).items() if k in ("agent", "seq", "tick", "t", "x", "y")}
    assert reason(AgentState, packed(fields | {"schema": SCHEMA + 1, "theta": 0.0, "e_x": 0.0})) == "version"


def test_perturb_ack_carries_nan_for_not_applied() -> None:
    ack = PerturbAck(agent=3, applied=False, error="agent 3 not in the formation")
    got = Decoder(PerturbAck).decode(encode(ack))
    assert got.applied is False and math.isnan(got.t) and math.isnan(got.x)


def test_large_finite_floats_whose_sum_overflows_are_kept() -> None:
    msg = msgspec.structs.replace(GOOD[AgentState], x=1.7e308, y=1.7e308, e_x=1.7e308)  # type: ignore[type-var]
    assert Decoder(AgentState).decode(encode(msg)) == msg


def test_each_bad_class_lands_in_its_own_counter() -> None:
    dec, dropped = Decoder(AgentState), Counter[str]()
    good = as_map(GOOD[AgentState])
    no_t = {k: v for k, v in good.items() if k != "t"}
    payloads = [
        b"\x00garbage",
        encode(GOOD[AgentState])[:10],
        packed({"hello": 1}),
        packed(no_t),
        packed(good | {"schema": 2}),
        packed(good | {"x": math.nan}),
        packed(good | {"theta": -math.inf}),
        encode(GOOD[AgentState]),
    ]
    accepted = 0
    for p in payloads:
        try:
            dec.decode(p)
            accepted += 1
        except Dropped as exc:
            dropped[exc.reason] += 1
    assert accepted == 1
    assert dropped == {"malformed": 4, "version": 1, "non_finite": 2}


@pytest.mark.parametrize("kind", KINDS, ids=ids)
@given(payload=st.binary(max_size=256))
def test_random_bytes_raise_nothing_but_dropped(kind: type[msgspec.Struct], payload: bytes) -> None:
    try:
        msg = Decoder(kind).decode(payload)
    except Dropped as exc:
        assert exc.reason in ("malformed", "version", "non_finite")
    else:
        assert type(msg) is kind and msg.schema == SCHEMA


MSGPACK_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.floats()
    | st.text(max_size=8)
    | st.binary(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)


@pytest.mark.parametrize("kind", KINDS, ids=ids)
@given(data=st.data())
def test_random_maps_and_mutated_messages_raise_nothing_but_dropped(kind: type[msgspec.Struct], data: Any) -> None:
    """Any msgpack value, or a good message with fields replaced or added at random."""
    names = [f.name for f in msgspec.structs.fields(kind)]
    fields = as_map(GOOD[kind])
    changes = data.draw(st.dictionaries(st.sampled_from(names) | st.text(max_size=6), MSGPACK_VALUES, max_size=4))
    value = data.draw(st.one_of(MSGPACK_VALUES, st.just(fields | changes)))
    try:
        msg = Decoder(kind).decode(packed(value))
    except Dropped as exc:
        assert exc.reason in ("malformed", "version", "non_finite")
    else:
        assert type(msg) is kind and msg.schema == SCHEMA
        if kind is not PerturbAck:
            assert all(math.isfinite(x) for x in _floats(msgspec.structs.asdict(msg)))


def _floats(value: Any) -> list[float]:
    if isinstance(value, float):
        return [value]
    if isinstance(value, dict):
        value = list(value.values())
    if isinstance(value, list | tuple):
        return [x for v in value for x in _floats(v)]
    return []


@given(
    values=st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=7, max_size=7),
    agent=st.integers(0, 2**31),
)
def test_finite_states_round_trip(values: list[float], agent: int) -> None:
    fields = dict(zip(("t", "x", "y", "theta", "e_x", "e_y", "theta_e"), values, strict=True))
    msg = msgspec.structs.replace(GOOD[AgentState], agent=agent, **fields)  # type: ignore[type-var]
    assert Decoder(AgentState).decode(encode(msg)) == msg
