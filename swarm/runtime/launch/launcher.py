"""`swarm launch`: the supervisor, a dashboard if asked, and the robots' processes on this host.

Order, by lifecycle events (swarm.runtime.protocol.messages.LIFECYCLE) heard on the launcher's own bus,
which subscribes before any child starts: the supervisor, until it is ready; the dashboard,
until it says it is subscribed ("ready", who = dashboard), so a lockstep run cannot start
without it; then the robots. The supervisor and the dashboard connect to the launcher's
endpoint (and to --connect's, e.g. a benchmark's watch), so nothing they publish can come before
the launcher hears them; the robots connect to the supervisor's and find the others by gossip.

Children are plain subprocesses (never a fork of a process with an open Zenoh session), started
without SWARM_* variables: every option is on its command line, and DIR/logs/commands.sh keeps
those lines (restart a robot by hand with its line). Each logs to DIR/logs/NAME.log; the
launcher's own account is DIR/logs/launcher.log and, at the end, DIR/launcher.json.

Faults (restart policy "on-failure", the default): a robot process (agent or host) that dies is
reported (an "agent-exited" event on the formation's events key, the status table, the launch's
output) and started again with the same command line after a short backoff ("agent-restarted");
it resumes at its robots' last recorded poses (the supervisor's reference carries them). At
most `max_restarts` restarts per process: a crash loop ends, and that process is given up (the
others carry on; before the run started, everything stops, since the run could not start
complete). Exit codes 2 (bad options) and 3 (refused to start) are not restarted: the same
command line would be refused again. A realtime supervisor that dies without writing its results
is restarted too: it adopts the running formation and continues the recording in a new segment.
A dashboard that dies is reported, not restarted (its recording would start over). Policy
"never": any child that fails stops them all (the behaviour before restarts existed).

Ctrl-C or SIGTERM stops them all (the supervisor writes its recording first). The supervisor is
authoritative for the outcome: the exit code follows summary.json (swarm.runtime.recording.outcome:
0 completed, 1 degraded, 2 aborted or no verdict, 130 interrupted), and is at least 1 if a child
failed and was not restarted. A supervisor that died for good leaves its stream on disk: the
launcher rebuilds the results from it (swarm.runtime.recording.recovery), "aborted".
"""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import threading
import time
from contextlib import ExitStack
from typing import Any

from rich.console import Console
from rich.live import Live

from swarm.core.registry import plugin_roots
from swarm.runtime.bus.zenoh_bus import ZenohBus, zenoh_config
from swarm.runtime.launch.children import NOT_RESTARTED, Child, free_port, restart_delay_s, stop_all
from swarm.runtime.launch.plan import RESTART_POLICIES, Plan, commands
from swarm.runtime.launch.result import LaunchResult, Outcome, launch_result
from swarm.runtime.launch.status import StatusView, Watch
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import Event, encode

SUPERVISOR_READY_S = 30.0
DASHBOARD_READY_S = 60.0


class _Launch:
    """One launch: starts the children, tends them (restarts, give-ups), stops them."""

    def __init__(self, plan: Plan, console: Console) -> None:
        self.plan, self.console = plan, console
        self.logs = plan.out_dir / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)
        self.endpoint, self.launcher = (f"tcp/127.0.0.1:{free_port()}" for _ in range(2))
        self.cmds = commands(plan, self.endpoint, self.launcher)
        self.robots = {name: chunk for _, name, chunk in plan.robot_processes()}
        self.env = {k: v for k, v in os.environ.items() if not k.upper().startswith("SWARM_")}
        self.env["PYTHONUNBUFFERED"] = "1"
        if roots := plugin_roots():  # plug-ins imported from beside the scenario or the script: children too
            self.env["PYTHONPATH"] = os.pathsep.join([*roots, *filter(None, [self.env.get("PYTHONPATH")])])
        self.children: dict[str, Child] = {}
        self.stop_requested = threading.Event()
        self.aborted: str | None = None  # why the launcher stopped the run itself
        self.history: list[dict[str, Any]] = []
        self.notes: list[str] = []
        self.t0 = time.monotonic()
        self.own_log = (self.logs / "launcher.log").open("a", encoding="utf-8")
        self.bus: ZenohBus | None = None
        self.watch: Watch | None = None
        self.view: StatusView | None = None

    # ---- children ----

    def write_commands(self) -> None:
        head = "# swarm launch: every child's command line (environment without SWARM_*)"
        body = [head, f"cd {shlex.quote(os.getcwd())}", *(f"# {n}\n{shlex.join(c)}" for n, c in self.cmds.items())]
        (self.logs / "commands.sh").write_text("\n".join(body) + "\n")

    def start(self, name: str) -> Child:
        cmd = self.cmds[name]
        old = self.children.get(name)
        fh = old.log if old is not None else (self.logs / f"{name}.log").open("wb")
        if old is not None:
            marker = f"restart {old.restarts} of {self.plan.max_restarts} (after exit {old.exits[-1]})"
            fh.write(f"\n--- {marker} ---\n".encode())
        fh.write(f"$ {shlex.join(cmd)}\n".encode())
        fh.flush()
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=self.env, stdin=subprocess.DEVNULL)
        if old is None:
            self.children[name] = Child(name, cmd, proc, fh, robots=self.robots.get(name, []))
        else:
            old.proc, old.restart_at, old.expected_stop = proc, None, False
        self.say(f"started {name}, pid {proc.pid}", quiet=True)
        return self.children[name]

    def say(self, text: str, *, quiet: bool = False) -> None:
        """A line of the launcher's account: logs/launcher.log, and the status view unless quiet."""
        self.own_log.write(f"[{time.monotonic() - self.t0:8.3f} s] {text}\n")
        self.own_log.flush()
        if not quiet:
            self.notes.append(text)
            if self.view is not None:
                self.view.notes.append(text)

    def mission_t(self) -> float:
        """Mission time as last heard (the supervisor's metrics), for the launcher's events."""
        m = self.watch.latest if self.watch is not None else None
        return m.t if m is not None else 0.0

    def announce(self, kind: str, child: Child, **detail: Any) -> None:
        """An event on the formation's events key (and in launcher.json)."""
        t = self.mission_t()
        detail = {"who": "launcher", "process": child.name, **detail}
        self.history.append({"t": t, "wall_s": round(time.monotonic() - self.t0, 3), "kind": kind,
                             "agents": child.robots, **detail})  # fmt: skip
        if self.bus is not None:
            try:
                self.bus.put(self.keys.events, encode(Event(t=t, kind=kind, agents=child.robots, detail=detail)))
            except Exception:  # a closing session: the launcher's own record above is what counts
                pass

    @property
    def keys(self) -> Keys:
        return Keys(self.plan.scenario.formation)

    def dashboard_ready(self) -> bool:
        return self.watch is not None and self.watch.find("ready", "dashboard") is not None

    def run_started(self) -> bool:
        w = self.watch
        return w is not None and (w.find("run-started") is not None or w.find("supervisor-adopted") is not None)

    def run_stopping(self) -> bool:
        """The supervisor said "stopped" for the run it started (a forged one names no such run)."""
        if self.watch is None:
            return False
        started = self.watch.find("run-started")
        stopped = self.watch.find("stopped")
        return (
            started is not None
            and stopped is not None
            and stopped.detail.get("run") == started.detail.get("run")
            and bool(started.detail.get("run"))
        )

    def tend(self) -> None:
        """Look at every child: a failure is restarted, given up, or (policy never) stops them all."""
        now = time.monotonic()
        for c in list(self.children.values()):
            if c.given_up is not None or self.aborted or self.stop_requested.is_set():
                continue
            if c.restart_at is not None:
                if now >= c.restart_at and not self.run_stopping():
                    self.start(c.name)
                    self.announce("agent-restarted" if c.robots else f"{c.name}-restarted", c,
                                  pid=c.proc.pid, restarts=c.restarts, max_restarts=self.plan.max_restarts)  # fmt: skip
                    self.say(f"{c.name} restarted ({c.restarts} of {self.plan.max_restarts}), pid {c.proc.pid}")
                continue
            rc = c.proc.poll()
            if rc is None or c.name == "supervisor" or not c.exit_failed(rc):
                continue  # the supervisor is tended by the main loop; a clean exit is no fault
            self.failed(c, rc, now)

    def failed(self, c: Child, rc: int, now: float) -> None:
        c.exits.append(rc)
        why = self.not_restarted(c, rc)
        if why is None:
            c.restarts += 1
            delay = restart_delay_s(c.restarts, self.plan.restart_backoff_s)
            c.restart_at = now + delay
            text = f"{c.name} exited with {rc}; restarting it in {delay:g} s ({c.restarts} of {self.plan.max_restarts})"
        else:
            c.given_up = why
            text = f"{c.name} exited with {rc}; not restarted: {why}"
        kind = "agent-exited" if c.robots else f"{c.name}-exited"
        self.announce(kind, c, returncode=rc, restart=why is None, why="" if why is None else why)
        self.say(text)
        if why is not None and (self.plan.restart == "never" or (c.robots and not self.run_started())):
            self.aborted = f"{c.name} failed" + ("" if self.plan.restart == "never" else " before the run started")

    def not_restarted(self, c: Child, rc: int) -> str | None:
        if self.plan.restart == "never":
            return "--restart never"
        if self.run_stopping():
            return "the run is ending"
        if c.name == "dashboard":
            return "a dashboard is not restarted (its recording would start over)"
        if c.name == "supervisor" and self.plan.mode != "realtime":
            return "a lockstep run cannot be adopted by a new supervisor"
        if c.name == "supervisor" and not self.run_started():
            return "it died before the run started (there is no running formation to adopt)"
        if rc in NOT_RESTARTED:
            return NOT_RESTARTED[rc]
        if c.restarts >= self.plan.max_restarts:
            return f"it was restarted {c.restarts} times already (--max-restarts {self.plan.max_restarts})"
        return None

    def going(self) -> bool:
        """Still starting or running: no stop asked for, nothing made the launcher stop, a supervisor."""
        self.tend()
        sup = self.children.get("supervisor")
        return not self.stop_requested.is_set() and not self.aborted and (sup is None or sup.proc.poll() is None)

    def supervisor_done(self, sup: Child) -> bool:
        """The supervisor exited: done (a verdict, or one that cannot be restarted), or restart it."""
        rc = sup.proc.poll()
        if rc is None:
            return False
        if sup.restart_at is not None:
            return False  # restarting: tend() starts it when due
        if (self.plan.out_dir / "summary.json").exists() or not sup.exit_failed(rc) or self.stop_requested.is_set():
            return True
        self.failed(sup, rc, time.monotonic())  # died without results: restart (realtime) or give up
        return sup.restart_at is None

    # ---- the whole launch ----

    def run(self, status: bool) -> LaunchResult:
        # Only the main thread may take signals: a launch in a worker thread (swarm.launch_async) runs to its end.
        main = threading.current_thread() is threading.main_thread()
        signals = (signal.SIGINT, signal.SIGTERM) if main else ()
        old = {s: signal.signal(s, lambda *_: self.stop_requested.set()) for s in signals}
        self.write_commands()
        self.say(f"launch of {self.plan.scenario.name}: restart policy {self.plan.restart}", quiet=True)
        try:
            with ExitStack() as stack:
                self.bus = stack.enter_context(ZenohBus(zenoh_config(None, [], [self.launcher])))
                stack.callback(setattr, self, "bus", None)  # nothing is put on a closed session
                self.watch = watch = Watch(self.bus, self.keys)
                s = self.plan.scenario
                self.view = view = StatusView(watch, s.size, self.plan.mode, s.duration_s)
                sup = self.start("supervisor")
                if not watch.wait(watch.supervisor_ready, SUPERVISOR_READY_S, self.going) and self.going():
                    self.console.print(f"swarm launch: no supervisor ready after {SUPERVISOR_READY_S:g} s; going on")
                if "dashboard" in self.cmds and self.going():
                    self.start("dashboard")
                    ready = watch.wait(self.dashboard_ready, DASHBOARD_READY_S, self.going)
                    if not ready and self.going():
                        self.console.print(f"swarm launch: no dashboard ready after {DASHBOARD_READY_S:g} s; going on")
                for name in self.cmds:
                    if name not in ("supervisor", "dashboard") and self.going():
                        self.start(name)
                if status:
                    if not self.console.is_terminal:  # the final frame only, then a line break
                        stack.callback(self.console.print)
                    stack.enter_context(Live(view, console=self.console, refresh_per_second=2))
                while not self.stop_requested.is_set() and not self.aborted:
                    self.tend()
                    for c in self.children.values():
                        view.restarts.update({a: c.restarts for a in c.robots if c.restarts})
                    if self.supervisor_done(sup):
                        break
                    time.sleep(0.05)
        finally:
            stop_all(list(self.children.values()))
            for sig, h in old.items():
                signal.signal(sig, h)
        return self.result()

    def result(self) -> LaunchResult:
        """The launch's outcome (and launcher.json), once every child has stopped."""
        outcome = Outcome(self.aborted, self.stop_requested.is_set(), self.history, self.notes)
        result = launch_result(self.plan, list(self.children.values()), outcome)
        self.own_log.close()
        return result


def launch(plan: Plan, *, status: bool = True, console: Console | None = None) -> LaunchResult:
    if plan.restart not in RESTART_POLICIES:
        raise ValueError(f"restart policy {plan.restart!r}: must be one of {', '.join(RESTART_POLICIES)}")
    return _Launch(plan, console or Console()).run(status)
