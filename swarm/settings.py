"""One settings model for every swarm process, in layers: the scenario, then SWARM_* environment
variables, then command-line flags (each layer overrides the ones before it).

Every option is written here once: its type, the values it allows, its default and its help.
The flag --max-age is the field max_age, read from SWARM_MAX_AGE when the flag is absent; the
fields a scenario knows (formation, duration) fall back to the scenario's values, the scenario
being named first (SCENARIO or SWARM_SCENARIO; default the switching-graph demo). `resolve`
turns a bad value from any layer into one SettingsError line naming it and what is allowed.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, Field, ValidationError
from pydantic.fields import FieldInfo
from pydantic_settings import BaseSettings, PydanticBaseSettingsSource, SettingsConfigDict

from swarm.core.laws import LawName
from swarm.exceptions import ScenarioError, SwarmError
from swarm.scenario import GENERATED, RangeGraph, Scenario, load_scenario, parse_graph_option
from swarm.scenario.conditions import Violation, enforce
from swarm.scenario.demo import lattice_demo, switching_demo
from swarm.setting_types import (
    ENV_PREFIX,
    Allowed,
    Finite,
    Metres,
    Mode,
    Phase,
    Port,
    Pose,
    RobotId,
    Seconds,
    Words,
    explain,
    formation_name,
    from_text,
    graph_option,
    parse_ids,
)

#: The realtime loop period when neither --dt nor SWARM_DT gives one; formations of more than
#: LARGE_FORMATION robots run at LARGE_PERIOD_S (20 Hz: what a 2-core machine holds for 1000
#: robots in hosts, docs/benchmarks.md).
REALTIME_PERIOD_S = 0.02
LARGE_FORMATION = 200
LARGE_PERIOD_S = 0.05


class SettingsError(SwarmError):
    """A bad option value (flag, environment variable or scenario); the message is one line."""


class Settings(BaseSettings):
    """Every option of every swarm process (what each command reads of it: see its --help)."""

    model_config = SettingsConfigDict(
        env_prefix=ENV_PREFIX, env_ignore_empty=True, enable_decoding=False, extra="forbid"
    )

    # ---- what runs
    scenario: str = Field("demo-switching", description="scenario name (see `swarm scenarios`) or a TOML/JSON file")
    n: Annotated[int, Field(ge=2), Allowed("a whole number of robots, at least 2")] | None = Field(
        None, description="robots of a generated demo (demo-switching: 6, demo-lattice: 36)"
    )
    formation: Annotated[str, AfterValidator(formation_name)] = Field(
        description="formation name (default: the scenario's)"
    )
    mode: Mode = Field("realtime", description="lockstep (ticks) or realtime (mission clock)")
    dt: Seconds | None = Field(
        None,
        description=f"lockstep tick / realtime loop period [s] (default: the scenario's tick in lockstep, "
        f"{REALTIME_PERIOD_S:g} s in realtime, {LARGE_PERIOD_S:g} s over {LARGE_FORMATION} robots; agents "
        "take the supervisor's)",
    )
    duration: Seconds = Field(description="run length [s] (default: the scenario's)")
    graph: Annotated[str, AfterValidator(graph_option)] | None = Field(
        None, description="none | chain | ring | all-to-all | range:RADIUS[:HYSTERESIS]"
    )
    law: LawName | None = Field(None, description="the law instead of the scenario's")
    normaliser: Literal["thesis", "per-edge"] | None = Field(None, description="saturated laws' coupling normaliser")
    cell: Metres | None = Field(None, description="range-partitioned state keys with cells of this side [m]")
    allow: Words = Field((), description="run although these conditions fail (ids as printed; 'all')")
    out: Path | None = Field(None, description="results directory")

    # ---- robots
    id: RobotId | None = Field(None, description="robot id 1..N")
    agents: Annotated[tuple[int, ...], from_text(parse_ids)] | None = Field(
        None, description="robot ids, e.g. 1-50 or 1-3,7"
    )
    max_age: Seconds = Field(0.25, description="neighbour data older than this is not used [s]")
    phase: Phase = Field(
        0.0, description="realtime: tick this fraction of a period after each t_k (swarm launch spreads its processes)"
    )
    pose: Pose | None = Field(None, description="start pose x,y,theta instead of the scenario's")
    reference_timeout: Seconds = Field(60.0, description="wait this long for a supervisor [s]")
    max_perturbation: Metres = Field(5.0, description="refuse displacement requests larger than this [m]")
    supervisor_grace: Seconds = Field(
        5.0, description="without the supervisor, keep the formation this long, then stop the robots [s]"
    )
    orphan_timeout: Seconds = Field(60.0, description="then wait this long for a new supervisor before exiting [s]")

    # ---- supervisor and launcher
    join_timeout: Seconds = Field(60.0, description="wait this long for every agent [s]")
    hosts: Annotated[int, Field(ge=0), Allowed("a whole number, 0 or more")] = Field(
        0, description="run the robots in this many `swarm host` processes (0: one process per robot)"
    )
    restart: Literal["on-failure", "never"] = Field(
        "on-failure",
        description="a robot process that dies: restart it with the same command line (on-failure), "
        "or stop every process (never)",
    )
    max_restarts: Annotated[int, Field(ge=0), Allowed("a whole number, 0 or more")] = Field(
        5, description="restarts of one process before it is given up"
    )
    force: bool = Field(
        False, description="write into an --out that holds a run; start more processes than the resource check allows"
    )
    quiet: bool = Field(False, description="no live status table")
    aligned: bool = Field(
        False,
        description="realtime: every robot process ticks at t_k (default: the K processes tick at t_k + k/K of "
        "a period, so that they do not all want the CPU at once)",
    )
    dashboard: bool = Field(False, description="also run the Rerun dashboard")
    save: Path | None = Field(None, description="dashboard: record to this .rrd file")
    serve: bool = Field(False, description="dashboard: serve gRPC and the web viewer")
    spawn: bool = Field(False, description="dashboard: open the native viewer (needs a display)")
    bind: str = Field("127.0.0.1", description="dashboard: the address --serve listens on")
    grpc_port: Port = Field(9876, description="dashboard: gRPC port of --serve")
    web_port: Port = Field(9090, description="dashboard: web viewer port of --serve")

    # ---- operator commands
    agent: RobotId | None = Field(None, description="the robot to displace")
    dx: Finite | None = Field(None, description="displacement in x [m]")
    dy: Finite | None = Field(None, description="displacement in y [m]")
    timeout: Seconds = Field(10.0, description="wait this long for the supervisor's answer [s]")

    # ---- Zenoh and logging
    zenoh_config: Path | None = Field(None, description="JSON5 Zenoh config file (default: swarm's peer config)")
    connect: Words = Field((), description="endpoints to connect to")
    listen: Words | None = Field(None, description="endpoints to listen on")
    zenoh_mode: Literal["peer", "client", "router"] | None = Field(None, description="override the config's mode")
    log_level: Annotated[Literal["DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL"], from_text(str.upper)] = Field(
        "INFO", description="log level"
    )

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        return init_settings, env_settings, ScenarioLayer(settings_cls)  # flags, environment, scenario

    # ---- what the processes derive from the settings

    @property
    def base_scenario(self) -> Scenario:
        """The named scenario (a generated demo resized by n), before any option changes it."""
        return scenario_named(self.scenario, self.n)

    def period_s(self, s: Scenario) -> float:
        """The lockstep tick or realtime loop period: dt, else the scenario's tick or the realtime default."""
        if self.dt is not None:
            return self.dt
        if self.mode == "lockstep":
            return s.dt_s
        return LARGE_PERIOD_S if s.size > LARGE_FORMATION else REALTIME_PERIOD_S

    def run_scenario(self, *, tick: bool | None = None) -> Scenario:
        """The scenario with the options applied: formation, duration, graph, law, normaliser, cell,
        and dt when it is the tick (lockstep; `tick=True` for the simulator)."""
        s = self.base_scenario
        if self.law is not None and self.law != s.law.name:
            s = with_controller(s, self.law)
        changes: dict[str, Any] = {}
        if self.formation != s.formation:
            changes["formation"] = self.formation
        if self.duration != s.duration_s:
            changes["duration_s"] = self.duration
        if self.dt is not None and (self.mode == "lockstep" if tick is None else tick):
            changes["dt_s"] = self.dt
        graph = parse_graph_option(self.graph) if self.graph is not None else s.graph
        if self.cell is not None:
            if not isinstance(graph, RangeGraph):
                raise SettingsError(f"--cell partitions the key space by range: scenario {s.name!r} has a fixed graph")
            graph = graph.model_copy(update={"cell_m": self.cell})
        if graph != s.graph:
            changes["graph"] = graph.model_dump()
        law = s.law.model_dump()
        if self.law is not None and self.law != s.law.name:  # no controllers entry for it
            law["name"] = self.law
            if not self.law.startswith("saturated"):
                law["alpha"] = law["beta"] = None
        if self.normaliser is not None:
            law["normaliser"] = self.normaliser
        if law != s.law.model_dump():
            changes["law"] = law
        try:
            return s.replace(**changes) if changes else s
        except ValidationError as exc:
            wrong = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors())
            raise SettingsError(f"the options make scenario {s.name!r} invalid: {wrong}") from None

    def violations(self, s: Scenario, period_s: float) -> list[Violation]:
        """The theorems' conditions at the period the run will use (ConditionError unless allowed)."""
        return enforce(s if s.dt_s == period_s else s.replace(dt_s=period_s), self.allow)

    def robot_ids(self, s: Scenario, *, several: bool = False) -> list[int]:
        """--id (one robot) or --agents (a host's), checked against the scenario's robots 1..N."""
        ids = list(self.agents or ()) if several else [self.id] if self.id is not None else []
        if not ids:
            which = "robots with --agents (or SWARM_AGENTS)" if several else "robot's id with --id (or SWARM_ID)"
            raise SettingsError(f"give the {which}")
        bad = [i for i in ids if not 1 <= i <= s.size]
        if bad:
            raise SettingsError(f"robots {bad} are outside 1..{s.size}, the robots of scenario {s.name!r}")
        return ids


def with_controller(s: Scenario, law: str) -> Scenario:
    """The scenario under `law` with that law's parameters from the scenario's controllers file
    (swarm/scenario/controllers/NAME.toml, the one `swarm compare` runs: Chapter 6's gains, plants
    and saturations per controller), if it has an entry for the law; else the scenario as it is."""
    from swarm.io.compare import controller_scenario, controllers_path, load_controllers

    for name in (s.name, s.name.removesuffix("-disconnected")):
        path = controllers_path(name)
        if path.exists():
            entry = load_controllers(path).entries.get(law)
            if entry is None:
                return s
            over = {k: v for k, v in entry.items() if k != "draft"}
            try:
                return controller_scenario(s, law, over, str(path))
            except ScenarioError as exc:
                raise SettingsError(f"--law {law}: {exc}") from None
    return s


class ScenarioLayer(PydanticBaseSettingsSource):
    """The lowest layer: formation and duration of the scenario that the layers above name."""

    def get_field_value(self, field: FieldInfo, field_name: str) -> tuple[Any, str, bool]:
        return None, field_name, False

    def __call__(self) -> dict[str, Any]:
        state = self.current_state
        name = state.get("scenario") or self.settings_cls.model_fields["scenario"].default
        try:
            n = None if state.get("n") is None else int(state["n"])
        except (TypeError, ValueError):
            n = None  # validation names the bad value
        if n is not None and n < 2:
            n = None  # likewise: -n 0 or -n -3 is refused by the field, not taken for "the default size"
        s = scenario_named(str(name), n)
        return {"formation": s.formation, "duration": s.duration_s}


@functools.lru_cache(maxsize=16)
def scenario_named(name: str, n: int | None = None) -> Scenario:
    """A scenario by name or path; n resizes a generated demo (and must match any other's size).
    ScenarioError in one line: the scenario, each invalid field with its value, what it must be."""
    if n is None or name not in GENERATED:
        try:
            s = load_scenario(name)
        except ScenarioError as exc:
            raise ScenarioError(_one_line(name, exc)) from None
        if n is not None and n != s.size:
            raise ScenarioError(
                f"-n {n} is not valid for scenario {s.name!r}: it has {s.size} robots "
                f"(-n resizes only {' and '.join(GENERATED)})"
            )
        return s
    try:
        return switching_demo(n) if name == "demo-switching" else lattice_demo(n)
    except ValueError as exc:
        raise ScenarioError(f"-n {n} is not valid for scenario {name!r}: {exc}") from None


def _one_line(name: str, exc: ScenarioError) -> str:
    """A scenario file's validation errors on one line, each with the value it refused."""
    cause = exc.__cause__
    if not isinstance(cause, ValidationError):
        return " ".join(line.strip() for line in str(exc).splitlines())
    wrong = []
    for err in cause.errors():
        where = ".".join(str(p) for p in err["loc"]) or "(top level)"
        value = err.get("input")
        shown = f" = {value!r}" if isinstance(value, int | float | str | bool) else ""
        msg = str(err["msg"]).removeprefix("Value error, ")  # a validator's own words
        if msg.startswith("Input should be "):
            msg = "must be " + msg.removeprefix("Input should be ")
        wrong.append(f"{where}{shown}: {msg}")
    return f"{name}: invalid scenario: {'; '.join(wrong)}"


def resolve(flags: Mapping[str, Any] | None = None) -> Settings:
    """Settings from the flags given (field name -> raw value), the environment and the scenario."""
    flags = dict(flags or {})
    try:
        return Settings(**flags)
    except ValidationError as exc:
        raise SettingsError(explain(exc, flags, Settings.model_fields)) from None
