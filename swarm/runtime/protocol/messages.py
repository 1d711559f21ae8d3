"""Wire messages (msgpack via msgspec), schema version 1, and their validating decoders.

Every message carries ``schema``; a decoder drops (and names the reason for) garbage, truncated
payloads, other schema versions, non-finite numbers and senders outside the formation.
"""

from __future__ import annotations

import math
import operator
import sys
from typing import Annotated, Any, TypeVar

import msgspec

SCHEMA = 1

#: A float that must be finite, checked by msgspec as it decodes (NaN fails both bounds, an infinity
#: one): the hot message's floats cost no separate walk (decode 2.1 -> 1.0 us per AgentState).
Finite = Annotated[float, msgspec.Meta(ge=-sys.float_info.max, le=sys.float_info.max)]


class AgentState(msgspec.Struct, kw_only=True, omit_defaults=True):
    """Published by agent `agent` at tick `tick` (mission time t): its pose and errors at t,
    the input (v, omega) it computed for tick `input_tick` from `neighbours`, and its health.

    Fields at their defaults are left out of the payload (a decoder fills them in): a unicycle's
    state carries none of the other plants' and laws' empty fields (516 -> 396 B, decode ~1.5 -> 1.0 us).
    The schema always goes out (a factory's value is never left out), so versions stay told apart.
    """

    schema: int = msgspec.field(default_factory=lambda: SCHEMA)
    agent: int
    seq: int
    tick: int
    t: Finite
    x: Finite
    y: Finite
    theta: Finite
    e_x: Finite
    e_y: Finite
    theta_e: Finite
    v: Finite = 0.0
    omega: Finite = 0.0
    input_tick: int = -1
    neighbours: list[int] = []
    candidates: list[int] = []
    ref_revision: int = 0
    loop_period_s: Finite = 0.0
    deadline_misses: int = 0
    nbr_age_max_s: Finite = 0.0
    dropped: dict[str, int] = {}
    mode: str = "lockstep"
    sent_at: Finite = 0.0  # mission time just before the put (realtime)
    rx_latency_p50_s: Finite = 0.0  # delivery latency of neighbours' states received lately
    rx_latency_p99_s: Finite = 0.0
    rx_rate_hz: Finite = 0.0  # states received per second, all senders
    nbr_age_p99_s: Finite = 0.0
    degree_exceeded: int = 0  # ticks with more neighbours than the range graph's max_degree
    cell: list[int] | None = None  # partitioned key space: the cell it puts on and listens around
    # Beyond the Chapter 4 laws on unicycles (swarm/core/step.py says who needs what; defaults
    # keep older senders decodable):
    extra: list[Finite] = []  # the plant state beyond the pose at t: [phi] car-like, [v, omega] dynamic
    error_rate: list[Finite] = []  # cascade-dynamic: robot-frame error rates (3.6) at t, 3 floats
    e_rate: list[Finite] = []  # formations with car-likes: world-frame error rate e_i' at t, 2 floats
    stage: int = 0  # 1: the second exchange of tick `tick` (lockstep, car-likes), e_rate set
    input_applied: list[Finite] = []  # [v, omega] the safety filter let through (empty: v, omega limited)
    safety_active: bool = False  # the safety filter changed this robot's last input
    safety_feasible: bool = True  # ... and met every barrier
    law_failed: str = ""  # why this robot's law failed (it is halted since); empty while it runs


class Reference(msgspec.Struct, kw_only=True):
    """The virtual centre and the law: the whole scenario as JSON, with a revision number."""

    schema: int = SCHEMA
    revision: int
    scenario_json: str
    mode: str = "lockstep"
    period_s: float = 0.0  # lockstep tick or realtime loop period
    alive: list[int] = []  # agents the supervisor sees alive (in query replies)
    run: str = ""  # this run's id (a nonce): Tick, Clock and Control of another run are ignored
    # In query replies: the last recorded pose of each robot, (agent, x, y, theta, t), so a
    # restarted agent resumes where its robot was instead of at the scenario's start.
    resume: list[tuple[int, float, float, float, float]] = []


class Tick(msgspec.Struct, kw_only=True):
    """Lockstep: advance to tick k at mission time t; perturbations [agent, dx, dy] apply first.

    A window of ticks: with `last` > k the agents go on through ticks k + 1 .. last by themselves
    (t_j = j * period, the scheduled perturbations of those ticks in `later` as [tick, agent, dx, dy]),
    each tick still waiting for the tick-j states it couples with; the supervisor grants the next
    window before this one runs out, so it is never on a tick's critical path.
    """

    schema: int = SCHEMA
    k: int
    t: float
    perturbations: list[tuple[int, float, float]] = []
    ref_revision: int = 0
    run: str = ""
    last: int = -1  # the window's last tick; -1 (or k): this tick only
    later: list[tuple[int, int, float, float]] = []
    alive: list[int] = []  # the agents the supervisor sees live: a peer's token may reach an agent later

    @property
    def final(self) -> int:
        """The last tick of this window."""
        return max(self.k, self.last)


class StateLog(msgspec.Struct, kw_only=True):
    """Lockstep: the states robot `agent` published since its last log, each the exact payload it
    put on its state key, for the supervisor to record (off every tick's critical path)."""

    schema: int = SCHEMA
    agent: int
    states: list[bytes]


#: Most states one StateLog may carry (robots log every LOG_TICKS ticks or sooner in lockstep, every
#: 0.25-1 s in realtime: swarm/runtime/node/robots.py); a longer one is dropped as "oversized".
MAX_LOG_STATES = 4096


class Clock(msgspec.Struct, kw_only=True):
    """Realtime: the supervisor's mission time when it sent this."""

    schema: int = SCHEMA
    seq: int
    t: float
    ref_revision: int = 0
    run: str = ""


class Control(msgspec.Struct, kw_only=True):
    schema: int = SCHEMA
    command: str  # "stop"
    reason: str = ""
    run: str = ""


class Perturb(msgspec.Struct, kw_only=True):
    """Displace `agent` by (dx, dy) at its first tick with t >= t_apply (None: next tick)."""

    schema: int = SCHEMA
    agent: int
    dx: float
    dy: float
    t_apply: float | None = None


class PerturbAck(msgspec.Struct, kw_only=True):
    schema: int = SCHEMA
    agent: int
    applied: bool
    t: float = math.nan
    tick: int = -1
    x: float = math.nan
    y: float = math.nan
    error: str = ""


class Metrics(msgspec.Struct, kw_only=True):
    schema: int = SCHEMA
    t: float
    tick: int
    alive: list[int]
    I: float
    V: float
    components: int
    edges: list[tuple[int, int]]
    e_norm: dict[str, float]
    loop_period_s: dict[str, float]
    deadline_misses: dict[str, int]
    nbr_age_max_s: dict[str, float]
    dropped: dict[str, int]
    progress: float = 0.0
    mode: str = "lockstep"
    min_distance_m: float = -1.0  # the closest pair's distance at this tick (-1: fewer than two robots)
    min_pair: list[int] = []  # its two robot ids
    safety_active: list[int] = []  # robots whose safety filter changed their input at this tick


#: Lifecycle events on the events key (kind), in the order a run goes through them. The launcher,
#: tests and benchmarks wait on these, never on log text. "stopped" carries detail["reason"].
LIFECYCLE = ("ready", "run-started", "agent-joined", "agent-left", "stopped")
#: Fault events: a message refused at a trust boundary (detail: who refused, reason, key), an
#: agent that lost the supervisor, halted its robots, or was restarted by the launcher.
FAULTS = (
    "refused",
    "supervisor-lost",
    "robots-halted",
    "robots-resumed",
    "agent-restarted",
    "supervisor-adopted",
    "agent-dropped",
    "agent-resumed",
    "disk-error",
    "agent-exited",
    "supervisor-exited",
    "supervisor-restarted",
    "dashboard-exited",
)


class Event(msgspec.Struct, kw_only=True):
    schema: int = SCHEMA
    t: float
    kind: str
    agents: list[int] = []
    detail: dict[str, Any] = {}


_encoder = msgspec.msgpack.Encoder()
T = TypeVar("T", bound=msgspec.Struct)


def encode(msg: msgspec.Struct) -> bytes:
    return _encoder.encode(msg)


class Dropped(Exception):
    """A message was rejected; `reason` is its counter name."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


def _all_finite(value: Any) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, list | tuple):
        return all(_all_finite(v) for v in value)
    if isinstance(value, dict):
        return all(_all_finite(v) for v in value.values())
    return True


class Decoder:
    """Decode one message type strictly: raises Dropped(reason) for anything unusable."""

    def __init__(self, kind: type[T]) -> None:
        self.kind = kind
        self._dec = msgspec.msgpack.Decoder(kind)
        self._any = msgspec.msgpack.Decoder()
        # The finiteness check runs on every message: scalar floats at once, containers walked.
        fields = msgspec.structs.fields(kind)
        scalars = [f.name for f in fields if f.type is float]
        self._scalars = operator.attrgetter(*scalars) if len(scalars) > 1 else None
        plain: list[Any] = [int, str, bool, list[int], dict[str, int], list[int] | None, list[bytes]]
        plain += [Finite, list[Finite]]  # msgspec checked them
        plain += [] if self._scalars is None else [float]
        # Lists of floats (AgentState's rates and extras: empty for most laws) are summed as one.
        lists = [f.name for f in fields if f.type == list[float]]
        self._lists = operator.attrgetter(*lists) if len(lists) > 1 else None
        plain += [] if self._lists is None else [list[float]]
        self._walk = [f.name for f in fields if f.type not in plain]
        # PerturbAck's NaN defaults say "not applied"; an all-Finite message has nothing left to check.
        self._check = kind is not PerturbAck and bool(scalars or lists or self._walk)

    def decode(self, payload: bytes) -> Any:
        try:
            return self._decode(payload)
        except RecursionError as exc:  # msgpack nested thousands deep (in an unknown or Any field)
            raise Dropped("malformed", "nested too deeply") from exc

    def _decode(self, payload: bytes) -> Any:
        try:
            msg: Any = self._dec.decode(payload)
        except msgspec.ValidationError as exc:
            # A well-formed message of another schema version is told apart from garbage.
            try:
                raw = self._any.decode(payload)
            except msgspec.DecodeError:
                raise Dropped("malformed", str(exc)) from exc
            if isinstance(raw, dict) and raw.get("schema") not in (None, SCHEMA):
                raise Dropped("version", f"schema {raw.get('schema')!r}, expected {SCHEMA}") from exc
            if not _all_finite(raw):  # a Finite field's bound
                raise Dropped("non_finite", str(exc)) from exc
            raise Dropped("malformed", str(exc)) from exc
        except msgspec.DecodeError as exc:
            raise Dropped("malformed", str(exc)) from exc
        if msg.schema != SCHEMA:
            raise Dropped("version", f"schema {msg.schema}, expected {SCHEMA}")
        if self._check and not self._finite(msg):
            raise Dropped("non_finite")
        return msg

    def _finite(self, msg: Any) -> bool:
        if self._scalars is not None:
            values = self._scalars(msg)
            # NaN and infinities survive a sum; a sum that overflowed is checked value by value.
            if not math.isfinite(sum(values)) and not all(map(math.isfinite, values)):
                return False
        if self._lists is not None:
            lists = self._lists(msg)
            if not math.isfinite(sum(map(sum, lists))) and not all(math.isfinite(v) for lst in lists for v in lst):
                return False
        return not self._walk or all(_all_finite(getattr(msg, f)) for f in self._walk)
