"""Processes that publish bad messages on a formation's keys, for the integration tests.

python -m tests.runtime.garbage ENDPOINT FORMATION COUNT
    COUNT rounds of garbage, truncated, wrong-version, NaN, id-mismatched and unknown-sender
    states on agents 2 and 5's state keys (agents skip their own key, so two), and agent 99's.

python -m tests.runtime.garbage fuzz --listen EP --formation F --agents N --seed S --seconds D
    Seeded fuzzing (`Fuzzer`) from a peer session on EP (start the formation with --connect EP).
    It prints "ready" once its session is open, "fuzzing" once it has heard the run (the
    supervisor's clock and reference, a state of every agent, every agent's liveliness token),
    then fuzzes for D seconds at --rate rounds a second ("warm" after the first second) and prints
    "done {report}" (JSON: what it
    sent by target and form, the replies, and `findings`: replies that accepted a forgery).
    --dry connects, waits and reports the same way but sends nothing (a clean run's twin).

What the fuzzer sends, on every key a swarm process listens to (states, flat and odd keys that
match the agents' subscription; reference, tick, clock, control, events, metrics; queries on
perturb/<i>, cmd/perturb, cmd/reference and reference), as payloads of every schema:
random bytes, truncated and bit-flipped messages, other schema versions, messages of another
schema, deeply nested msgpack, padded messages (an unknown 64 KiB field), and the key's own schema
mutated from what the run really sends: huge, negative, NaN and infinite numbers, wrong types,
wrong agent ids, replayed states, Clock/Tick/Control of a foreign run id (never the real one),
references whose scenario is invalid, perturbations out of bounds. Every forgery is invalid by
construction (at least two defects where one field mutation could undo one): what an unsecured
runtime can tell apart. Valid-looking forgeries (the real run id on a Control) are the secured
variant's to refuse (tests/deploy/test_secure_acl.py). Not fuzzed: liveliness tokens (a forged
agent token is a membership claim, not a message), and replies (no process queries during a run
but for perturbations, which the fuzzer never sends valid).
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence
from typing import Any

import msgspec
import zenoh

from swarm.runtime.bus.zenoh_bus import zenoh_config
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import (
    AgentState,
    Clock,
    Control,
    Decoder,
    Dropped,
    Event,
    Metrics,
    Perturb,
    PerturbAck,
    Reference,
    Tick,
    encode,
)


def legacy(endpoint: str, formation: str, count: int) -> None:
    good = AgentState(agent=2, seq=10**9, tick=10**9, t=1e9, x=0, y=0, theta=0, e_x=0, e_y=0, theta_e=0)
    valid = encode(good)
    bad_version = msgspec.msgpack.encode({**msgspec.structs.asdict(good), "schema": 99})
    nan = encode(msgspec.structs.replace(good, x=float("nan")))
    wrong_id = encode(msgspec.structs.replace(good, agent=3))
    stranger = encode(msgspec.structs.replace(good, agent=99))
    with zenoh.open(zenoh_config(None, [endpoint], [])) as s:
        time.sleep(1.0)  # let the routes settle
        for _ in range(count):
            for victim in (2, 5):  # agents skip their own key, so use two
                key = f"swarm/{formation}/agent/{victim}/state"
                s.put(key, b"\x00garbage\xff\xfe not msgpack")
                s.put(key, valid[: len(valid) // 2])
                s.put(key, bad_version)
                s.put(key, nan)
                s.put(key, wrong_id)
            s.put(f"swarm/{formation}/agent/99/state", stranger)
            time.sleep(0.01)
        time.sleep(0.5)
    print("sent", count)


# ---- hostile values -------------------------------------------------------------------------

U64_MAX = 2**64 - 1
HUGE_FLOATS = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e9, -1e9, 5e-324]
HUGE_INTS = [U64_MAX, 2**63 - 1, -(2**63), 10**12, -1, 0]
WRONG_TYPES: list[Any] = ["x", [], {}, None, True, b"\x00\xff", [math.nan] * 3]


def hostile(rng: random.Random, value: Any) -> Any:
    """A value of the same kind as `value`, out of any sane range, or one of the wrong type."""
    if rng.random() < 0.25:
        return rng.choice(WRONG_TYPES)
    if isinstance(value, bool):
        return rng.choice([2, "true", None])
    if isinstance(value, int):
        return rng.choice(HUGE_INTS)
    if isinstance(value, float):
        return rng.choice(HUGE_FLOATS)
    if isinstance(value, str):
        return rng.choice(["", "x" * 10_000, "é\u0000\ud7ff", "stop", "../../**"])
    if isinstance(value, list | tuple):
        return rng.choice(
            [
                list(range(10_000)),
                [[math.nan, math.inf, -1e308]] * 50,
                [[1, 2, 3, 4, 5, 6]] * 100,
                [None, "x", {}],
                [U64_MAX] * 100,
            ]
        )
    if isinstance(value, dict):
        return rng.choice(
            [{str(i): 1e308 for i in range(1000)}, {"": None}, {"a" * 1000: math.nan}, {"1": [U64_MAX] * 100}]
        )
    return rng.choice(WRONG_TYPES)


def fields_of(msg: msgspec.Struct) -> dict[str, Any]:
    """A message as a plain dict, to be made hostile field by field and encoded as a map."""
    return msgspec.structs.asdict(msg)


def foreign_run(rng: random.Random, real: str) -> str:
    """A run id that is not this run's: empty, random, very long, or the real one with a change."""
    changed = (real[:-1] + ("0" if real[-1:] != "0" else "1")) if real else "x"
    return rng.choice(["", f"{rng.getrandbits(64):016x}", "r" * 10_000, changed])


def deep(depth: int) -> bytes:
    """msgpack arrays nested `depth` deep (a decoder that recurses per level overflows)."""
    return b"\x91" * depth + b"\xc0"


def map_with_raw(fields: dict[str, Any], raw_key: str, raw_value: bytes) -> bytes:
    """A msgpack map of `fields` plus one entry whose value is given as raw msgpack bytes."""
    out = bytearray(b"\xde" + (len(fields) + 1).to_bytes(2, "big"))
    for k, v in fields.items():
        out += msgspec.msgpack.encode(k) + msgspec.msgpack.encode(v)
    out += msgspec.msgpack.encode(raw_key) + raw_value
    return bytes(out)


# ---- what the run really sends, and forgeries of it -----------------------------------------


class Captured:
    """The real traffic the fuzzer heard: the supervisor's reference and clock, agents' states."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.reference: Reference | None = None
        self.clock: Clock | None = None
        self.states: dict[int, list[AgentState]] = {}
        self.alive: set[int] = set()

    def state(self, msg: AgentState) -> None:
        with self.lock:
            history = self.states.setdefault(msg.agent, [])
            history.append(msg)
            if len(history) > 400:
                del history[:200]

    def latest_state(self, agent: int) -> AgentState | None:
        with self.lock:
            h = self.states.get(agent)
            return h[-1] if h else None

    def old_state(self, rng: random.Random, agent: int) -> AgentState | None:
        with self.lock:
            h = self.states.get(agent)
            return h[rng.randrange(max(1, len(h) // 2))] if h else None


def invalid_scenario(rng: random.Random, scenario_json: str) -> str:
    """The run's scenario made invalid: NaN or infinite numbers, the wrong robots, bad JSON."""
    try:
        d = json.loads(scenario_json)
    except ValueError:
        d = {}
    kind = rng.randrange(10)
    if kind == 0:
        return rng.choice(["", "null", "[]", "{", "{}", '{"name": 1}', "\x00\xff", "x" * 100_000])
    if kind == 1 and isinstance(d.get("reference"), dict):
        traj = d["reference"].get("trajectory", {})
        traj["centre"] = [rng.choice([math.nan, math.inf, -math.inf]), 0.0]
    elif kind == 2 and d.get("robots"):
        d["robots"] = d["robots"][:1]  # one robot: the others are no longer in the formation
    elif kind == 3 and d.get("robots"):
        d["robots"] = [{**r, "id": r["id"] + 10} for r in d["robots"]]  # other ids
    elif kind == 4 and d.get("robots"):
        d["robots"] = [*d["robots"], {**d["robots"][0], "id": len(d["robots"]) + 1}]  # one robot more
    elif kind == 5 and d.get("robots"):
        d["robots"] = [{**r, "id": d["robots"][0]["id"]} for r in d["robots"]]  # duplicate ids
    elif kind == 6:
        d["dt_s"] = rng.choice([0.0, -0.02, math.nan, math.inf])
    elif kind == 7:
        d["duration_s"] = rng.choice([-5.0, math.nan, math.inf, 0.0])
    elif kind == 8 and d.get("robots"):
        d["robots"][0]["initial"] = [math.nan, math.inf, 0.0]
    else:
        d["law"] = {"name": "no-such-law"}
    return json.dumps(d)  # json writes NaN and Infinity, which strict JSON does not have


class Forger:
    """Templates of each schema, from the captured run, each invalid for the key it is sent on."""

    def __init__(self, rng: random.Random, captured: Captured, agents: int) -> None:
        self.rng = rng
        self.cap = captured
        self.agents = agents

    @property
    def run(self) -> str:
        ref = self.cap.reference
        return ref.run if ref is not None else ""

    def state(self, agent: int) -> dict[str, Any]:
        rng = self.rng
        real = self.cap.latest_state(agent)
        if real is None:
            real = AgentState(agent=agent, seq=1, tick=1, t=1.0, x=0, y=0, theta=0, e_x=0, e_y=0, theta_e=0)
        base = fields_of(real)
        defects: list[Callable[[], None]] = [
            lambda: base.update(t=rng.choice([1e9, base["t"] + 1e6, -1e6, base["t"] - 100.0, 1e308])),
            lambda: base.update(seq=rng.choice([10**12, 2**63 - 1, U64_MAX, max(0, base["seq"] - 1000), -1])),
            lambda: base.update(agent=rng.choice([a for a in (0, 99, -1, *range(1, self.agents + 1)) if a != agent])),
        ]
        if rng.random() < 0.3:
            base.update(tick=rng.choice([10**9, -5, U64_MAX]), input_tick=rng.choice([10**9, -(2**63)]))
        for defect in rng.sample(defects, 2):
            defect()
        return base

    def reference(self) -> dict[str, Any]:
        rng = self.rng
        ref = self.cap.reference
        base = fields_of(ref if ref is not None else Reference(revision=1, scenario_json="{}"))
        base["scenario_json"] = invalid_scenario(rng, base["scenario_json"])
        base["revision"] = rng.choice([base["revision"] + 1, 10**6, 2**63 - 1, U64_MAX, -1, 0])
        base["run"] = rng.choice([base["run"], foreign_run(rng, base["run"])])
        return base

    def tick(self) -> dict[str, Any]:
        rng = self.rng
        clock = self.cap.clock
        t = clock.t if clock is not None else 1.0
        return fields_of(
            Tick(
                k=rng.choice([int(t / 0.02) + 1, 10**9, U64_MAX, -1]),
                t=rng.choice([t + 0.02, 1e9, -1.0, math.nan]),
                perturbations=rng.choice([[], [(1, 0.1, 0.1)], [(2, 1e12, 1e12)], [(99, math.nan, 0.0)]]),
                ref_revision=rng.choice([1, 10**6]),
                run=foreign_run(rng, self.run),
            )
        )

    def clock(self) -> dict[str, Any]:
        rng = self.rng
        real = self.cap.clock
        seq, t = (real.seq, real.t) if real is not None else (1, 1.0)
        return fields_of(
            Clock(
                seq=rng.choice([seq + 1, seq + 10**9, U64_MAX, 0, -1]),
                t=rng.choice([t + 5.0, 1e9, t - 100.0, 1e308, -1e9, t]),
                ref_revision=rng.choice([1, 10**6, -1]),
                run=foreign_run(rng, self.run),
            )
        )

    def control(self) -> dict[str, Any]:
        rng = self.rng
        return fields_of(
            Control(
                command=rng.choice(["stop", "STOP", "", "restart", "stop" * 1000]),
                reason=rng.choice(["fuzz", "completed", "x" * 10_000]),
                run=foreign_run(rng, self.run),
            )
        )

    def perturb(self, agent: int) -> dict[str, Any]:
        rng = self.rng
        base = fields_of(Perturb(agent=agent, dx=0.05, dy=0.0))
        defects: list[Callable[[], None]] = [
            lambda: base.update(dx=rng.choice([1e12, -1e12, 1e308, math.nan, math.inf])),
            lambda: base.update(dy=rng.choice([1e12, -1e308, math.nan, -math.inf])),
            lambda: base.update(t_apply=rng.choice([1e9, -1e9, math.nan, math.inf, 1e308])),
            lambda: base.update(agent=rng.choice([a for a in (0, 99, -1, *range(1, self.agents + 1)) if a != agent])),
        ]
        for defect in rng.sample(defects, 2):
            defect()
        return base

    def perturb_ack(self) -> dict[str, Any]:
        rng = self.rng
        return fields_of(
            PerturbAck(
                agent=rng.randrange(-1, self.agents + 2),
                applied=True,
                t=rng.choice([math.nan, 1e9]),
                tick=rng.choice([-1, U64_MAX]),
                x=math.inf,
                y=math.nan,
            )
        )

    def metrics(self) -> dict[str, Any]:
        rng = self.rng
        n = self.agents
        fields = fields_of(
            Metrics(
                t=rng.choice([1e9, math.nan, -1.0]),
                tick=rng.choice([U64_MAX, -1, 10**9]),
                alive=rng.choice([list(range(1, n + 1)), list(range(10_000)), [99, -1]]),
                I=rng.choice([math.inf, 1e308, -1.0]),
                V=rng.choice([math.nan, 0.0]),
                components=rng.choice([-1, 10**9]),
                edges=[(99, 100)] * 1000,
                e_norm={str(i): rng.choice([math.nan, 1e308]) for i in range(1, n + 1)},
                loop_period_s={"1": -1.0},
                deadline_misses={"1": U64_MAX},
                nbr_age_max_s={"99": math.inf},
                dropped={"x" * 1000: -1},
                progress=rng.choice([math.nan, 1e9, -1.0]),
                mode=rng.choice(["realtime", "lockstep", "x"]),
            )
        )
        fields["edges"] = rng.choice([[(1, 2)], fields["edges"], [(1, 1, 1)]])
        return fields

    def event(self) -> dict[str, Any]:
        rng = self.rng
        return fields_of(
            Event(
                t=rng.choice([1e9, math.nan, -1.0, 0.0]),
                kind=rng.choice(["stopped", "run-started", "agent-left", "ready", "refused", "x" * 5000, ""]),
                agents=rng.choice([[99], list(range(10_000)), [-1, U64_MAX], [1, 2]]),
                detail=rng.choice([{"reason": "completed"}, {"who": "supervisor"}, {str(i): i for i in range(2000)}]),
            )
        )

    def of(self, schema: str, agent: int = 1) -> dict[str, Any]:
        makers: dict[str, Callable[[], dict[str, Any]]] = {
            "AgentState": lambda: self.state(agent),
            "Reference": self.reference,
            "Tick": self.tick,
            "Clock": self.clock,
            "Control": self.control,
            "Perturb": lambda: self.perturb(agent),
            "PerturbAck": self.perturb_ack,
            "Metrics": self.metrics,
            "Event": self.event,
            "StateLog": lambda: self.state_log(agent),
        }
        return makers[schema]()

    def state_log(self, agent: int) -> dict[str, Any]:
        """A log as the supervisor takes it: a few of the agent's states, some of them hostile."""
        rng = self.rng
        states = [payload(rng, self, "AgentState", agent)[1] for _ in range(rng.randrange(1, 4))]
        return {"schema": 1, "agent": rng.choice([agent, agent, 99, -1]), "states": states}


SCHEMAS = [
    "AgentState",
    "Reference",
    "Tick",
    "Clock",
    "Control",
    "Perturb",
    "PerturbAck",
    "Metrics",
    "Event",
    "StateLog",
]
#: (form, weight): how a payload is made (see the module docstring).
FORMS = [
    ("random", 12),
    ("truncated", 8),
    ("bitflip", 8),
    ("version", 5),
    ("other-schema", 10),
    ("mutated", 45),
    ("padded", 5),
    ("deep", 2),
    ("replay", 5),
]


def payload(
    rng: random.Random, forger: Forger, schema: str, agent: int = 1, forms: Sequence[tuple[str, int]] = FORMS
) -> tuple[str, bytes]:
    """(form, payload) for a key whose own schema is `schema`."""
    form = rng.choices([f for f, _ in forms], [w for _, w in forms])[0]
    if form == "replay" and schema != "AgentState":
        form = "mutated"
    if form == "random":
        n = rng.choice([0, 1, 2, 8, 64, 512, 4096, 65536])
        return form, rng.randbytes(n)
    if form == "other-schema":
        schema = rng.choice([s for s in SCHEMAS if s != schema])
        return form, msgspec.msgpack.encode(forger.of(schema, agent))
    if form == "replay":
        old = forger.cap.old_state(rng, agent)
        if old is not None:
            return form, encode(old)
        form = "mutated"
    fields = forger.of(schema, agent)
    if form == "mutated":  # at most one field more: a template has two defects, so one always stays
        for name in rng.sample(sorted(fields), rng.randrange(0, 2)):
            if name != "schema":
                fields[name] = hostile(rng, fields[name])
        return form, msgspec.msgpack.encode(fields)
    if form == "version":
        fields["schema"] = rng.choice([0, 2, 99, -1, "1", None, 1.5, U64_MAX])
        return form, msgspec.msgpack.encode(fields)
    if form == "padded":
        fields["pad"] = rng.randbytes(65536)
        return form, msgspec.msgpack.encode(fields)
    if form == "deep":
        raw = deep(rng.choice([1000, 100_000]))
        return form, raw if rng.random() < 0.3 else map_with_raw(fields, rng.choice(["detail", "neighbours", "x"]), raw)
    data = bytearray(msgspec.msgpack.encode(fields))
    if form == "truncated":
        return form, bytes(data[: rng.randrange(len(data))])
    for _ in range(rng.randrange(1, 9)):  # bitflip
        data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
    return form, bytes(data)


# ---- the fuzzer -----------------------------------------------------------------------------

#: "warm" is printed this long into the fuzzing: every process's memory takes a one-time step of
#: about 20 MB with the first hostile traffic, then levels off (measured: the same at 10 and 100
#: rounds a second, and in a bare Zenoh subscriber whose callback does nothing: Zenoh's receive
#: side), so growth that goes on is measured from there.
WARM_S = 1.0


class Fuzzer:
    def __init__(self, session: Any, formation: str, agents: int, seed: int, skip: Sequence[str] = ()) -> None:
        self.s = session
        self.forms = [(f, w) for f, w in FORMS if f not in skip]
        self.peers = 0
        self.k = Keys(formation)
        self.agents = agents
        self.rng = random.Random(seed)
        self.cap = Captured()
        self.forger = Forger(self.rng, self.cap, agents)
        self.sent: Counter[str] = Counter()
        self.replies: Counter[str] = Counter()
        self.findings: list[str] = []
        self.lock = threading.Lock()
        self._subs: list[Any] = []
        self.capturing = True
        k = self.k
        ids = list(range(1, agents + 1))
        #: State keys: the agents' own, and odd ones that match their subscription (swarm/<f>/**/agent/*/state).
        self.odd_state_keys = [
            k.state(99),
            k.state(0),
            f"{k.base}/agent/-1/state",
            f"{k.base}/agent/abc/state",
            f"{k.base}/agent/{'9' * 30}/state",
            f"{k.base}/cell/0/0/agent/2/state",
            f"{k.base}/cell/x/y/agent/3/state",
            f"{k.base}/x/agent/{ids[-1]}/state",
        ]
        self.other_puts = {
            k.reference: "Reference",
            k.tick: "Tick",
            k.clock: "Clock",
            k.control: "Control",
            k.events: "Event",
            k.metrics: "Metrics",
        }

    # -- listening to the real run

    def listen(self) -> None:
        k = self.k
        states, clocks = Decoder(AgentState), Decoder(Clock)

        def on_state(sample: Any) -> None:
            if not self.capturing:  # from then on, our own forgeries come back to us too
                return
            try:
                self.cap.state(states.decode(sample.payload.to_bytes()))
            except Exception:  # Dropped, and whatever else our own forgeries raise
                pass

        def on_clock(sample: Any) -> None:
            try:
                msg = clocks.decode(sample.payload.to_bytes())
            except Exception:
                return
            ref = self.cap.reference
            if ref is None or msg.run == ref.run:  # our own forgeries come back to us too
                self.cap.clock = msg

        self._subs = [self.s.declare_subscriber(k.all_states, on_state), self.s.declare_subscriber(k.clock, on_clock)]

    def ready(self) -> bool:
        """The run is on and the fuzzer reaches every process (their tokens come on direct links)."""
        k = self.k
        if self.cap.reference is None:
            for r in self.s.get(k.reference, timeout=1.0):
                if r.ok is not None:
                    try:
                        self.cap.reference = Decoder(Reference).decode(r.ok.payload.to_bytes())
                    except Dropped:
                        pass
        alive = {k.agent_of(str(r.ok.key_expr)) for r in self.s.liveliness().get(k.all_alive, timeout=1.0) if r.ok}
        self.cap.alive = {a for a in alive if a is not None}
        with self.cap.lock:
            heard = set(self.cap.states)
        everyone = set(range(1, self.agents + 1))
        self.peers = len(list(self.s.info.peers_zid()))
        return (
            self.cap.reference is not None
            and self.cap.clock is not None
            and everyone <= self.cap.alive
            and everyone <= heard
        )

    # -- sending

    def put(self, key: str, schema: str, agent: int = 1) -> None:
        form, data = payload(self.rng, self.forger, schema, agent, self.forms)
        self.s.put(key, data)
        self.sent[f"put {key.removeprefix(self.k.base + '/')} {form}"] += 1

    def query(self) -> None:
        k, rng = self.k, self.rng
        target = rng.choices(["agent", "perturb", "set_reference", "reference"], [40, 25, 20, 15])[0]
        agent = rng.choice([*range(1, self.agents + 1), 99])
        if target == "agent":
            key, (form, data) = k.agent_perturb(agent), payload(rng, self.forger, "Perturb", agent, self.forms)
        elif target == "perturb":
            key, (form, data) = k.perturb, payload(rng, self.forger, "Perturb", agent, self.forms)
        elif target == "set_reference":
            ref = self.cap.reference
            form = "invalid-scenario"
            data = invalid_scenario(rng, ref.scenario_json if ref else "{}").encode()
            if rng.random() < 0.3:
                form, data = payload(rng, self.forger, "Reference", agent, self.forms)
            key = k.set_reference
        else:
            key, (form, data) = k.reference, payload(rng, self.forger, "Perturb", agent, self.forms)
        label = f"query {key.removeprefix(k.base + '/')} {form}"
        self.sent[label] += 1

        def on_reply(reply: Any) -> None:
            ok = reply.ok is not None
            body = (reply.ok if ok else reply.err).payload.to_bytes()
            with self.lock:
                self.replies[f"{label.split()[1]} {'ok' if ok else 'err'}"] += 1
                if ok and target in ("agent", "perturb"):
                    try:
                        ack = msgspec.msgpack.decode(body)
                    except msgspec.DecodeError:
                        ack = None
                    if isinstance(ack, dict) and ack.get("applied") is True:
                        self.findings.append(f"{label}: applied {ack}")
                if ok and target == "set_reference":
                    try:
                        answer = json.loads(body)
                    except ValueError:
                        answer = None
                    if isinstance(answer, dict) and answer.get("ok") is True:
                        self.findings.append(f"{label}: reference changed {answer}")

        self.s.get(key, on_reply, payload=data, timeout=1.0)

    def round(self) -> None:
        rng = self.rng
        if rng.random() < 0.7:
            agent = rng.randrange(1, self.agents + 1)
            self.put(self.k.state(agent), "AgentState", agent)
        else:
            self.put(rng.choice(self.odd_state_keys), "AgentState", rng.randrange(1, self.agents + 1))
        for key, schema in self.other_puts.items():
            if rng.random() < 0.35:
                self.put(key, schema, rng.randrange(1, self.agents + 1))
        if rng.random() < 0.35:  # what the supervisor records: the agents' logs
            agent = rng.randrange(1, self.agents + 1)
            self.put(rng.choice([self.k.log(agent), self.k.log(99)]), "StateLog", agent)
        if rng.random() < 0.12:
            self.query()

    def fuzz(self, seconds: float, rate_hz: float, on_warm: Callable[[], None] = lambda: None) -> None:
        """Rounds at rate_hz for `seconds`; on_warm() after the first WARM_S (see fuzz_main)."""
        period = 1.0 / rate_hz
        self.capturing = False
        start = time.monotonic()
        n = 0
        warm = False
        while (now := time.monotonic()) < start + seconds:
            if not warm and now >= start + min(WARM_S, seconds / 2):
                warm = True
                on_warm()
            self.round()
            n += 1
            time.sleep(max(0.0, start + n * period - now))

    def report(self, seed: int, seconds: float) -> dict[str, Any]:
        with self.lock:
            return {
                "seed": seed,
                "seconds": seconds,
                "messages": sum(self.sent.values()),
                "sent": dict(sorted(self.sent.items())),
                "replies": dict(sorted(self.replies.items())),
                "findings": list(self.findings),
                "peers": self.peers,  # when it started: the processes it reached directly
                "forms": [f for f, _ in self.forms],
            }


def fuzz_main(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(prog="python -m tests.runtime.garbage fuzz")
    p.add_argument("--listen", action="append", default=[])
    p.add_argument("--connect", action="append", default=[])
    p.add_argument("--formation", required=True)
    p.add_argument("--agents", type=int, required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--seconds", type=float, default=4.0)
    p.add_argument("--rate", type=float, default=100.0, help="rounds a second (about 3 puts each)")
    p.add_argument("--wait", type=float, default=60.0, help="give up if the run is not heard by then")
    p.add_argument("--dry", action="store_true", help="send nothing (a clean run's twin)")
    p.add_argument("--skip", action="append", default=[], choices=[f for f, _ in FORMS], help="leave out a form")
    a = p.parse_args(argv)
    with zenoh.open(zenoh_config(None, a.connect, a.listen)) as s:
        f = Fuzzer(s, a.formation, a.agents, a.seed, a.skip)
        f.listen()
        print("ready", flush=True)
        deadline = time.monotonic() + a.wait
        while not f.ready():
            if time.monotonic() > deadline:
                print(f"not-ready alive={sorted(f.cap.alive)} states={sorted(f.cap.states)}", flush=True)
                return 1
            time.sleep(0.1)
        print("fuzzing", flush=True)
        if a.dry:
            time.sleep(min(WARM_S, a.seconds / 2))
            print("warm", flush=True)
            time.sleep(a.seconds - min(WARM_S, a.seconds / 2))
        else:
            f.fuzz(a.seconds, a.rate, lambda: print("warm", flush=True))
        time.sleep(1.0)  # the last replies
        print("done " + json.dumps(f.report(a.seed, a.seconds)), flush=True)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] == ["fuzz"]:
        return fuzz_main(args[1:])
    legacy(args[0], args[1], int(args[2]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
