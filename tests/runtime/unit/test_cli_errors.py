"""Hostile and unlucky input to the command line: one line naming the value and what is allowed,
exit 2, before any process or Zenoh session starts; the resource check; --out and --force; the
launcher's restart bookkeeping (with stand-in children: no Zenoh)."""

from __future__ import annotations

import os
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from swarm.cli import main
from swarm.runtime.launch import children, launcher, resources
from swarm.runtime.launch.plan import Plan
from swarm.runtime.launch.resources import ResourceError, check_resources, estimate
from swarm.runtime.launch.result import LaunchResult
from swarm.runtime.recording.outcome import exit_code
from swarm.scenario import load_scenario
from swarm.scenario.demo import switching_demo

SCENARIOS = Path(__file__).resolve().parents[3] / "swarm" / "scenario" / "scenarios"


@pytest.fixture(autouse=True)
def clean_env(monkeypatch: pytest.MonkeyPatch) -> pytest.MonkeyPatch:
    """No SWARM_* of the machine running the tests; this machine: 2 cores, 24 GiB available;
    and no launch ever starts a process here (launch() is a stand-in that records its plan)."""
    for name in list(os.environ):
        if name.upper().startswith("SWARM_"):
            monkeypatch.delenv(name)
    monkeypatch.setattr(resources, "available_memory_mib", lambda: 24 * 1024.0)
    monkeypatch.setattr(resources, "cores", lambda: 2)
    return monkeypatch


@pytest.fixture
def launched(monkeypatch: pytest.MonkeyPatch) -> list[Plan]:
    plans: list[Plan] = []

    def fake(plan: Plan, *, status: bool = True, console: Any = None) -> LaunchResult:
        plans.append(plan)
        return LaunchResult(0, plan.out_dir, None)

    monkeypatch.setattr(launcher, "launch", fake)
    return plans


def one_line(capsys: pytest.CaptureFixture[str], argv: list[str], code: int = 2) -> str:
    assert main(argv) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def bad_scenario(tmp_path: Path, value: str) -> Path:
    text = (SCENARIOS / "thesis-4.4.toml").read_text()
    path = tmp_path / f"bad-{value}.toml"
    path.write_text(text.replace("initial = [0.74, 0.0, 0.0]", f"initial = [{value}, 0.0, 0.0]", 1))
    return path


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--dt", "-0.01"], "--dt -0.01 is not valid: must be a positive, finite number of seconds"),
        (["--dt", "0"], "--dt 0 is not valid: must be a positive, finite number of seconds"),
        (["--dt", "nan"], "--dt nan is not valid: must be a positive, finite number of seconds"),
        (["--duration", "-5"], "--duration -5 is not valid: must be a positive, finite number of seconds"),
        (["--duration", "inf"], "--duration inf is not valid: must be a positive, finite number of seconds"),
        (["-n", "2"], "-n 2 is not valid for scenario 'thesis-4.4': it has 4 robots (-n resizes only"),
        (["-n", "-3"], "-n -3 is not valid: must be a whole number of robots, at least 2"),
        (["-n", "0"], "-n 0 is not valid: must be a whole number of robots, at least 2"),
        (["--out", "/proc/x"], "--out /proc/x is not a directory swarm can write to"),
        (["--formation", "a/*"], "--formation a/* is not valid: must use only letters, digits"),
        (["--hosts", "-1"], "--hosts -1 is not valid: must be a whole number, 0 or more"),
        (["--restart", "sometimes"], "--restart sometimes is not valid: must be 'on-failure' or 'never'"),
        (["--max-restarts", "-1"], "--max-restarts -1 is not valid: must be a whole number, 0 or more"),
        (["--supervisor-grace", "0"], "--supervisor-grace 0 is not valid: must be a positive, finite number"),
        (["--orphan-timeout", "nan"], "--orphan-timeout nan is not valid: must be a positive, finite number"),
        (["--max-perturbation", "inf"], "--max-perturbation inf is not valid: must be a positive, finite number"),
    ],
)
def test_launch_refuses_a_bad_value_in_one_line(
    capsys: pytest.CaptureFixture[str], launched: list[Plan], argv: list[str], says: str
) -> None:
    err = one_line(capsys, ["launch", "thesis-4.4", "--quiet", *argv])
    assert err.startswith("swarm: ") and says in err, err
    assert launched == []


def test_n_of_a_generated_demo_names_its_own_limit(capsys: pytest.CaptureFixture[str], launched: list[Plan]) -> None:
    err = one_line(capsys, ["launch", "-n", "2", "--quiet"])
    assert "-n 2 is not valid for scenario 'demo-switching': the switching demo needs at least 3 robots" in err
    err = one_line(capsys, ["launch", "-n", "0", "--quiet"])  # never "the default size" (6 robots)
    assert "-n 0 is not valid" in err and launched == []


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_a_non_finite_initial_pose_in_a_scenario_file_is_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, launched: list[Plan], value: str
) -> None:
    path = bad_scenario(tmp_path, value)
    for argv in (["simulate", str(path), "--out", str(tmp_path / "o")], ["launch", str(path), "--quiet"]):
        err = one_line(capsys, argv)
        assert f"{path}: invalid scenario: robots.0.initial.0 = {value}: must be a finite number" in err, err
    assert not (tmp_path / "o").exists() and launched == []


def test_the_processes_refuse_bad_values_before_opening_a_session(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    err = one_line(capsys, ["supervisor", "thesis-4.4", "--formation", "a/*"])
    assert err.startswith("swarm supervisor: --formation a/* is not valid"), err
    err = one_line(capsys, ["supervisor", "thesis-4.4", "--out", "/proc/x"])
    assert "--out /proc/x is not a directory swarm can write to" in err, err
    err = one_line(capsys, ["agent", "thesis-4.4", "--id", "1", "--supervisor-grace", "-1"])
    assert err.startswith("swarm agent: --supervisor-grace -1 is not valid"), err
    err = one_line(capsys, ["host", "thesis-4.4", "--agents", "1,1"])
    assert err.startswith("swarm host: --agents 1,1 is not valid: names a robot twice"), err
    err = one_line(capsys, ["host", "thesis-4.4", "--agents", "3-5"])
    assert "robots [5] are outside 1..4, the robots of scenario 'thesis-4.4'" in err, err
    err = one_line(capsys, ["agent", str(bad_scenario(tmp_path, "nan")), "--id", "1"])
    assert "robots.0.initial.0 = nan: must be a finite number" in err, err


def test_out_holding_a_run_is_refused_unless_forced(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, launched: list[Plan]
) -> None:
    out = tmp_path / "run"
    assert main(["simulate", "thesis-4.3.1", "--duration", "2", "--out", str(out)]) == 0
    capsys.readouterr()
    before = (out / "summary.json").read_bytes()
    for argv in (["simulate", "thesis-4.3.1", "--duration", "3"], ["launch", "thesis-4.4", "--quiet"]):
        err = one_line(capsys, [*argv, "--out", str(out)])
        assert f"--out {out} already holds a run (summary.json, trajectory.csv)" in err and "--force" in err, err
    assert (out / "summary.json").read_bytes() == before and launched == []
    (out / "stream").mkdir()
    assert "(summary.json, trajectory.csv, stream)" in one_line(capsys, ["launch", "--out", str(out), "--quiet"])
    # --force: the launch goes ahead over it, the earlier run's results and stream segments removed first.
    (out / "stream" / "segment-1.msgpack").write_bytes(b"")
    assert main(["launch", "thesis-4.4", "--quiet", "--out", str(out), "--force"]) == 0
    said = capsys.readouterr().out
    assert f"replacing the earlier run in {out}/" in said and len(launched) == 1
    assert not (out / "summary.json").exists() and not (out / "stream" / "segment-1.msgpack").exists()
    assert main(["simulate", "thesis-4.3.1", "--duration", "3", "--out", str(out), "--force"]) == 0


def test_launch_hands_the_new_options_on(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, launched: list[Plan]
) -> None:
    argv = ["launch", "thesis-4.4", "--quiet", "--out", str(tmp_path / "r"), "--restart", "never"]
    argv += ["--max-restarts", "2", "--supervisor-grace", "2.5", "--max-perturbation", "0.5", "--orphan-timeout", "9"]
    main(argv)
    (plan,) = launched
    assert plan.restart == "never" and plan.max_restarts == 2
    args = " ".join(plan.agent_args)
    assert "--max-perturbation 0.5" in args and "--supervisor-grace 2.5" in args and "--orphan-timeout 9.0" in args


def test_agent_options_come_from_the_settings() -> None:
    from swarm.cli.process import agent_options
    from swarm.settings import resolve

    o = agent_options(resolve({"max_perturbation": "0.3", "supervisor_grace": "1.5", "orphan_timeout": "7"}), [1])
    assert (o.max_perturbation_m, o.supervisor_grace_s, o.orphan_timeout_s) == (0.3, 1.5, 7.0)
    d = agent_options(resolve(), [1])
    assert (d.max_perturbation_m, d.supervisor_grace_s, d.orphan_timeout_s, d.phase) == (5.0, 5.0, 60.0, 0.0)
    assert agent_options(resolve({"phase": "0.25"}), [1]).phase == 0.25


@pytest.mark.parametrize("value", ["1", "1.5", "-0.1", "nan", "half"])
def test_a_phase_outside_zero_to_one_is_refused(value: str) -> None:
    from swarm.settings import SettingsError, resolve

    with pytest.raises(SettingsError, match="0 <= phase < 1"):
        resolve({"phase": value})


def phases(plan: Plan) -> dict[str, float]:
    from swarm.runtime.launch.plan import commands

    out = {}
    for name, cmd in commands(plan, "tcp/127.0.0.1:1", "tcp/127.0.0.1:2").items():
        if name.startswith(("agent-", "host-")):
            out[name] = float(cmd[cmd.index("--phase") + 1]) if "--phase" in cmd else 0.0
    return out


def test_launch_spreads_its_robot_processes_over_the_period_unless_aligned() -> None:
    assert phases(plan_of(4)) == {"agent-1": 0.0, "agent-2": 0.25, "agent-3": 0.5, "agent-4": 0.75}
    assert sorted(phases(plan_of(12, hosts=3)).values()) == [0.0, 1 / 3, 2 / 3]
    assert set(phases(replace(plan_of(4), spread=False)).values()) == {0.0}
    assert set(phases(replace(plan_of(4), mode="lockstep")).values()) == {0.0}  # lockstep has no clock to spread


def test_aligned_reaches_the_plan(tmp_path: Path, launched: list[Plan]) -> None:
    main(["launch", "thesis-4.4", "--quiet", "--out", str(tmp_path / "a"), "--aligned"])
    main(["launch", "thesis-4.4", "--quiet", "--out", str(tmp_path / "b")])
    assert [p.spread for p in launched] == [False, True]


# ---- the resource check ----


def plan_of(n: int, hosts: int = 0, duration_s: float = 40.0, dashboard: bool = False) -> Plan:
    s = switching_demo(n, duration_s=duration_s)
    return Plan(Path("x.json"), s, "realtime", 0.02, Path("out"), hosts=hosts, dashboard=[] if dashboard else None)


def test_resource_check_refuses_what_the_machine_cannot_hold_and_suggests_hosts() -> None:
    need = estimate(plan_of(1000))  # the issue's: -n 1000 on a 2-core, 24 GiB machine
    assert need.processes == 1000 and need.robot_mib == 1000 * resources.AGENT_PROCESS_MIB
    with pytest.raises(ResourceError) as err:
        check_resources(plan_of(1000), available_mib=24 * 1024, n_cores=2)
    said = str(err.value)
    assert "1000 robot processes need about 66.4 GiB (68 MiB each)" in said and "--hosts 2" in said, said
    assert "\n" not in said
    with pytest.raises(ResourceError, match="more than 64 per core: run the robots in a few processes with --hosts 2"):
        check_resources(plan_of(300), available_mib=1e9, n_cores=2)
    ok = check_resources(plan_of(1000, hosts=2), available_mib=24 * 1024, n_cores=2)
    assert ok.processes == 2 and ok.total_mib < 24 * 1024
    with pytest.raises(ResourceError, match="record less"):  # the supervisor's recording alone is too big
        check_resources(plan_of(1000, hosts=2, duration_s=40000), available_mib=24 * 1024, n_cores=2)
    check_resources(plan_of(6), available_mib=2048, n_cores=2)  # the default demo fits a small machine
    assert estimate(plan_of(6, dashboard=True)).other_mib == resources.DASHBOARD_MIB


def test_launch_refuses_before_starting_anything_unless_forced(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, launched: list[Plan]
) -> None:
    out = tmp_path / "big"
    # A 1-s mission: the memory the robot processes need does not depend on it, and the conditions
    # --force still checks sample 1000 references over 1 s, not over the demo's 40 s.
    argv = ["launch", "-n", "1000", "--duration", "1", "--allow", "all", "--quiet", "--out", str(out)]
    err = one_line(capsys, argv)
    assert "1000 robot processes need about 66.4 GiB" in err and "--hosts 2" in err and "or --force" in err, err
    assert not out.exists() and launched == []
    assert main([*argv, "--force"]) == 0
    assert len(launched) == 1 and launched[0].scenario.size == 1000


# ---- the launcher's restart bookkeeping, with stand-in children (no Zenoh) ----


class _Events:
    def __init__(self, *kinds: str) -> None:
        self.kinds = set(kinds)
        self.latest = None

    def find(self, kind: str, who: str | None = None) -> object | None:
        return object() if kind in self.kinds else None


def _launch(tmp_path: Path, agent_code: str, **plan: Any) -> Any:
    from rich.console import Console

    s = load_scenario("thesis-4.3.1")
    p = Plan(tmp_path / "s.json", s, "realtime", 0.02, tmp_path, restart_backoff_s=0.01, **plan)
    run = launcher._Launch(p, Console(file=open(os.devnull, "w")))  # noqa: SIM115
    sleeper = [sys.executable, "-c", "import time; time.sleep(60)"]
    run.cmds = {"supervisor": sleeper, "agent-1": [sys.executable, "-c", agent_code], "agent-2": sleeper}
    for name in run.cmds:
        run.start(name)
    return run


def _tend_until(run: Any, done: Any, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        run.tend()
        time.sleep(0.01)
    assert done()


@pytest.mark.process
def test_a_crash_loop_ends_after_max_restarts(tmp_path: Path) -> None:
    run = _launch(tmp_path, "raise SystemExit(1)", max_restarts=3)
    run.watch = _Events("run-started")
    agent = run.children["agent-1"]
    try:
        _tend_until(run, lambda: agent.given_up is not None)
        assert agent.restarts == 3 and agent.exits == [1, 1, 1, 1]
        assert "restarted 3 times already (--max-restarts 3)" in agent.given_up
        kinds = [e["kind"] for e in run.history]
        assert kinds == ["agent-exited", "agent-restarted"] * 3 + ["agent-exited"], kinds
        assert all(e["agents"] == [1] for e in run.history)
        assert run.aborted is None  # after the run started: the others carry on
        assert run.children["agent-2"].proc.poll() is None
    finally:
        children.stop_all(list(run.children.values()), grace_s=5)
    result = run.result()
    assert result.failures and "agent-1 exited with 1" in result.failures[0]
    assert result.returncode == 2  # no summary.json: no verdict
    assert [e["kind"] for e in result.restarts][-1] == "agent-exited"


@pytest.mark.process
def test_refusals_are_not_restarted_and_before_the_run_they_stop_everything(tmp_path: Path) -> None:
    run = _launch(tmp_path, "raise SystemExit(3)")
    run.watch = _Events()  # the run has not started
    try:
        agent = run.children["agent-1"]
        _tend_until(run, lambda: agent.given_up is not None)
        assert agent.restarts == 0 and agent.given_up == "it refused to start"
        assert run.aborted == "agent-1 failed before the run started" and not run.going()
    finally:
        children.stop_all(list(run.children.values()), grace_s=5)
    run.result()


@pytest.mark.process
def test_restart_never_stops_everything_on_the_first_failure(tmp_path: Path) -> None:
    run = _launch(tmp_path, "import os, signal; os.kill(os.getpid(), signal.SIGKILL)", restart="never")
    run.watch = _Events("run-started")
    try:
        _tend_until(run, lambda: run.aborted is not None)
        assert run.aborted == "agent-1 failed" and run.children["agent-1"].exits == [-9]
    finally:
        children.stop_all(list(run.children.values()), grace_s=5)
    (tmp_path / "summary.json").write_text('{"runtime": {"stopped": "interrupted"}}')
    result = run.result()
    assert result.returncode == 1  # the launcher stopped a run a failure broke: not "interrupted"


def test_restart_backoff_doubles_up_to_sixteen_times_the_first() -> None:
    assert [children.restart_delay_s(k) for k in range(1, 8)] == [0.25, 0.5, 1.0, 2.0, 4.0, 4.0, 4.0]


def test_exit_code_follows_the_summary() -> None:
    codes = [exit_code({"runtime": {"stopped": s}}) for s in ("completed", "degraded", "aborted")]
    assert codes == [0, 1, 2] and exit_code({}) == 2


def test_status_table_marks_restarted_robots() -> None:
    from rich.console import Console

    from swarm.runtime.launch.status import robot_summary, robot_table
    from swarm.runtime.protocol.messages import Metrics

    m = Metrics(
        t=1.0, tick=50, alive=[1, 3], I=0.0, V=0.0, components=1, edges=[], e_norm={"1": 0.1, "2": 0.2, "3": 0.3},
        loop_period_s={}, deadline_misses={}, nbr_age_max_s={}, dropped={},
    )  # fmt: skip
    console = Console(width=120, record=True, file=open(os.devnull, "w"))  # noqa: SIM115
    console.print(robot_table(m, 3, {2: 1, 3: 2}))
    text = console.export_text()
    assert "down restarted x1" in text and "restarted x2" in text
    console.print(robot_summary(m, 3, {2: 1}))
    assert "2 x1" in console.export_text()
