"""The one settings model: scenario, then SWARM_* environment, then flags; bad values in one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from swarm.cli.flags import settings_from, zenoh_conf
from swarm.settings import REALTIME_PERIOD_S, Settings, SettingsError, resolve


@pytest.fixture(autouse=True)
def clean_env(monkeypatch: pytest.MonkeyPatch) -> pytest.MonkeyPatch:
    """No SWARM_* of the machine running the tests."""
    import os

    for name in list(os.environ):
        if name.upper().startswith("SWARM_"):
            monkeypatch.delenv(name)
    return monkeypatch


def test_defaults_come_from_the_default_scenario() -> None:
    s = resolve()
    assert s.scenario == "demo-switching" and s.formation == "demo" and s.duration == 40.0
    assert s.mode == "realtime" and s.dt is None and s.max_age == 0.25 and s.allow == ()
    assert s.period_s(s.base_scenario) == REALTIME_PERIOD_S


def test_scenario_then_environment_then_flags(clean_env: pytest.MonkeyPatch) -> None:
    assert (resolve({"scenario": "thesis-4.3.1"}).formation, resolve({"scenario": "thesis-4.3.1"}).duration) == (
        "thesis-4-3-1",
        50.0,
    )
    clean_env.setenv("SWARM_SCENARIO", "thesis-4.3.1")  # the environment names the scenario ...
    assert resolve().formation == "thesis-4-3-1"
    clean_env.setenv("SWARM_DURATION", "3")  # ... and overrides its values ...
    clean_env.setenv("SWARM_FORMATION", "env")
    s = resolve()
    assert (s.formation, s.duration) == ("env", 3.0)
    s = resolve({"duration": "5", "scenario": "demo-lattice"})  # ... and flags override both
    assert (s.scenario, s.formation, s.duration) == ("demo-lattice", "env", 5.0)
    assert s.run_scenario().duration_s == 5.0 and s.run_scenario().formation == "env"


def test_lists_from_the_environment_and_from_flags(clean_env: pytest.MonkeyPatch) -> None:
    clean_env.setenv("SWARM_ALLOW", "4.49, sampled-stability")
    clean_env.setenv("SWARM_CONNECT", "tcp/10.0.0.1:7447,tcp/10.0.0.2:7447")
    s = resolve()
    assert s.allow == ("4.49", "sampled-stability")
    assert s.connect == ("tcp/10.0.0.1:7447", "tcp/10.0.0.2:7447")
    assert resolve({"allow": ["all"]}).allow == ("all",)
    clean_env.setenv("SWARM_AGENTS", "1-3,6")
    clean_env.setenv("SWARM_POSE", "0.5,-1,0.25")
    s = resolve()
    assert s.agents == (1, 2, 3, 6) and s.pose == (0.5, -1.0, 0.25)


def test_every_node_reads_the_environment(clean_env: pytest.MonkeyPatch) -> None:
    """`swarm host` honours SWARM_ALLOW, `perturb` and `retune` SWARM_CONNECT and SWARM_TIMEOUT."""
    from agents.host import build_parser as host_parser
    from swarm.cli import build_parser

    clean_env.setenv("SWARM_ALLOW", "sampled-stability")
    clean_env.setenv("SWARM_TIMEOUT", "2.5")
    clean_env.setenv("SWARM_CONNECT", "tcp/192.0.2.1:7447")
    host = settings_from(host_parser().parse_args(["thesis-4.3.1", "--agents", "1-2"]))
    assert host.allow == ("sampled-stability",) and host.robot_ids(host.base_scenario, several=True) == [1, 2]
    for argv in (["perturb", "--agent", "1", "--dx", "0.1", "--dy", "0"], ["retune", "thesis-4.3.1"]):
        s = settings_from(build_parser().parse_args(argv))
        assert s.timeout == 2.5 and s.connect == ("tcp/192.0.2.1:7447",)
        assert json.loads(zenoh_conf(s, "tool").get_json("connect/endpoints")) == ["tcp/192.0.2.1:7447"]
    flags = settings_from(build_parser().parse_args(["perturb", "--agent", "2", "--timeout", "1"]))
    assert flags.timeout == 1.0 and flags.agent == 2


def test_period_and_the_scenario_a_run_uses() -> None:
    lock = resolve({"scenario": "thesis-4.3.1", "mode": "lockstep"})
    assert lock.period_s(lock.run_scenario()) == lock.base_scenario.dt_s
    lock = resolve({"scenario": "thesis-4.3.1", "mode": "lockstep", "dt": "0.001"})
    assert lock.run_scenario().dt_s == 0.001 and lock.period_s(lock.run_scenario()) == 0.001
    real = resolve({"scenario": "thesis-4.3.1", "dt": "0.01"})  # realtime: the period, not the tick
    assert real.run_scenario().dt_s == real.base_scenario.dt_s and real.period_s(real.run_scenario()) == 0.01
    assert resolve({"n": "12"}).base_scenario.size == 12
    lattice = resolve({"scenario": "demo-lattice", "n": "9", "cell": "1"}).run_scenario()
    assert lattice.size == 9 and lattice.graph.cell_m == 1.0  # type: ignore[union-attr]
    with pytest.raises(SettingsError, match="fixed graph"):
        resolve({"scenario": "thesis-4.3.1", "cell": "1"}).run_scenario()
    with pytest.raises(SettingsError, match=r"outside 1\.\.3"):
        resolve({"scenario": "thesis-4.3.1", "id": "4"}).robot_ids(resolve({"scenario": "thesis-4.3.1"}).base_scenario)


def test_a_zenoh_config_file_keeps_its_endpoints_unless_overridden() -> None:
    client = str(Path(__file__).resolve().parents[3] / "deploy" / "zenoh" / "client.json5")
    conf = zenoh_conf(resolve({"zenoh_config": client}), "agent")
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/router:7447"]
    conf = zenoh_conf(resolve({"zenoh_config": client, "connect": ["tcp/10.1.1.1:7447"]}), "agent")
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/10.1.1.1:7447"]
    router = zenoh_conf(resolve(), "router")
    assert json.loads(router.get_json("mode")) == "router"
    assert json.loads(router.get_json("listen/endpoints")) == ["tcp/0.0.0.0:7447"]


@pytest.mark.parametrize(
    ("env", "flags", "says"),
    [
        ({"SWARM_DT": "abc"}, {}, "SWARM_DT='abc' is not valid: must be a positive, finite number of seconds"),
        ({}, {"dt": "-1"}, "--dt -1 is not valid: must be a positive, finite number of seconds"),
        ({}, {"dt": "nan"}, "--dt nan is not valid: must be a positive, finite number of seconds"),
        ({"SWARM_DT": "0.01"}, {"dt": "inf"}, "--dt inf is not valid"),
        ({"SWARM_MODE": "fast"}, {}, "SWARM_MODE='fast' is not valid: must be 'lockstep' or 'realtime'"),
        ({"SWARM_HOSTS": "-2"}, {}, "SWARM_HOSTS='-2' is not valid: must be a whole number, 0 or more"),
        ({}, {"id": "0"}, "--id 0 is not valid: must be a robot id"),
        ({}, {"agents": "3-1"}, "--agents 3-1 is not valid: must be ids and ranges like 1-50 or 1-3,7"),
        ({}, {"agents": "1,1"}, "--agents 1,1 is not valid: names a robot twice"),
        ({"SWARM_POSE": "1,2"}, {}, "SWARM_POSE='1,2' is not valid: must be x,y,theta: 3 numbers"),
        ({}, {"graph": "star"}, "--graph star is not valid: must be none, chain, ring, all-to-all or range"),
        ({}, {"formation": "a/b"}, "--formation a/b is not valid: must use only letters"),
        ({"SWARM_LOG_LEVEL": "loud"}, {}, "SWARM_LOG_LEVEL='loud' is not valid: must be 'DEBUG'"),
        ({"SWARM_RESTART": "always"}, {}, "SWARM_RESTART='always' is not valid: must be 'on-failure' or 'never'"),
        ({}, {"supervisor_grace": "-1"}, "--supervisor-grace -1 is not valid: must be a positive, finite number"),
        ({}, {"n": "0"}, "-n 0 is not valid: must be a whole number of robots, at least 2"),
    ],
)
def test_bad_values_give_one_line_naming_them(
    clean_env: pytest.MonkeyPatch, env: dict[str, str], flags: dict[str, str], says: str
) -> None:
    for k, v in env.items():
        clean_env.setenv(k, v)
    with pytest.raises(SettingsError) as err:
        resolve(flags)
    assert says in str(err.value) and "\n" not in str(err.value)


def test_commands_exit_2_with_one_line_and_no_traceback(
    clean_env: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from agents.robot import main as agent_main
    from swarm.cli import main

    assert main(["simulate", "thesis-4.3.1", "--dt", "-1"]) == 2
    assert capsys.readouterr().err == "swarm: --dt -1 is not valid: must be a positive, finite number of seconds\n"
    assert main(["launch", "--dt", "nan", "--quiet"]) == 2
    assert "--dt nan is not valid" in capsys.readouterr().err
    clean_env.setenv("SWARM_DT", "abc")
    assert agent_main(["--id", "1"]) == 2
    err = capsys.readouterr().err
    assert err == "swarm agent: SWARM_DT='abc' is not valid: must be a positive, finite number of seconds\n"
    assert main(["perturb", "--agent", "1", "--dx", "0", "--dy", "0"]) == 2  # perturb reads SWARM_DT too
    clean_env.delenv("SWARM_DT")
    clean_env.setenv("SWARM_TIMEOUT", "-1")
    assert main(["retune", "thesis-4.3.1"]) == 2
    assert "SWARM_TIMEOUT='-1' is not valid" in capsys.readouterr().err


def test_every_default_is_the_model_s() -> None:
    """Flags carry no defaults of their own: an absent flag is absent from the namespace."""
    from swarm.cli import build_parser

    args = build_parser().parse_args(["launch"])
    assert not {k for k in vars(args) if k in Settings.model_fields}


def test_fault_settings_layer_like_the_others(clean_env: pytest.MonkeyPatch) -> None:
    s = resolve()
    assert (s.restart, s.max_restarts, s.force) == ("on-failure", 5, False)
    assert (s.max_perturbation, s.supervisor_grace, s.orphan_timeout) == (5.0, 5.0, 60.0)
    clean_env.setenv("SWARM_RESTART", "never")
    clean_env.setenv("SWARM_SUPERVISOR_GRACE", "2")
    clean_env.setenv("SWARM_FORCE", "1")
    s = resolve({"supervisor_grace": "3"})
    assert (s.restart, s.supervisor_grace, s.force) == ("never", 3.0, True)
