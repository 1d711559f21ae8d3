"""What `swarm launch` hears from its formation, and the live status it draws from that.

`Watch` subscribes (before any child starts) to the formation's lifecycle events and metrics;
the launcher waits on events, never on log text. `StatusView` is a rich renderable: a header,
a progress bar over mission time and a table per robot, or a summary of them all (counts, the
worst |e|, total deadline misses) when there are more than SUMMARY_ABOVE robots; the launcher's
restarts (per robot) and its last few notes on faults below.
"""

from __future__ import annotations

import math
import statistics
import threading
import time
from collections.abc import Callable

from rich.console import Group, RenderableType
from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn
from rich.table import Table
from rich.text import Text

from swarm.runtime.bus import Bus, Sample
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import FAULTS, LIFECYCLE, Decoder, Dropped, Event, Metrics

#: Above this many robots the status summarises them instead of listing each.
SUMMARY_ABOVE = 20
#: The launcher's notes (exits, restarts) shown under the table.
NOTES_SHOWN = 4


#: Event kinds the launcher keeps (lifecycle and faults), and how many at most.
KEPT = frozenset((*LIFECYCLE, *FAULTS))
MAX_EVENTS = 10_000


class Watch:
    """Lifecycle events (in arrival order) and the latest metrics of one formation."""

    def __init__(self, bus: Bus, keys: Keys) -> None:
        self.keys = keys
        self.events: list[Event] = []
        self.dropped = 0
        self.latest: Metrics | None = None
        self.supervisor_alive = False  # its liveliness token: readiness of a supervisor without "ready"
        self._cond = threading.Condition()
        self._events, self._metrics = Decoder(Event), Decoder(Metrics)
        bus.subscribe(keys.events, self._on_event)
        bus.subscribe(keys.metrics, self._on_metrics)
        bus.watch_alive(keys.supervisor_alive, self._on_supervisor)

    def _on_event(self, sample: Sample) -> None:
        try:
            ev: Event = self._events.decode(sample.payload)
        except Dropped:
            return
        if ev.kind not in KEPT:
            return  # edges, perturbations, refusals: the recording has them; the launcher needs none
        with self._cond:
            if len(self.events) >= MAX_EVENTS:
                self.dropped += 1  # a flood (forged events): memory stays bounded
                return
            self.events.append(ev)
            self._cond.notify_all()

    def _on_metrics(self, sample: Sample) -> None:
        try:
            m: Metrics = self._metrics.decode(sample.payload)
        except Dropped:
            return
        with self._cond:
            self.latest = m
            self._cond.notify_all()

    def _on_supervisor(self, sample: Sample) -> None:
        with self._cond:
            self.supervisor_alive = sample.kind == "put"
            self._cond.notify_all()

    def find(self, kind: str, who: str | None = None) -> Event | None:
        """The first event of this kind (and, for "ready", from whom: supervisor unless it says)."""
        with self._cond:
            for ev in self.events:
                if ev.kind == kind and (who is None or ev.detail.get("who", "supervisor") == who):
                    return ev
        return None

    def wait(self, ready: Callable[[], bool], timeout_s: float, keep_going: Callable[[], bool]) -> bool:
        """Until ready() (True) or timeout or not keep_going() (False); rechecked on every message."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not ready():
                left = deadline - time.monotonic()
                if left <= 0 or not keep_going():
                    return False
                self._cond.wait(min(left, 0.1))
        return True

    def supervisor_ready(self) -> bool:
        return self.find("ready", "supervisor") is not None or self.supervisor_alive

    def joined(self) -> set[int]:
        """Robots alive by the join/leave events so far."""
        alive: set[int] = set()
        with self._cond:
            for ev in self.events:
                if ev.kind == "agent-joined":
                    alive |= set(ev.agents)
                elif ev.kind == "agent-left":
                    alive -= set(ev.agents)
        return alive


class StatusView:
    """The live status of a launch (hand it to rich.live.Live; it renders afresh every refresh)."""

    def __init__(self, watch: Watch, n: int, mode: str, duration_s: float) -> None:
        self.watch, self.n, self.mode, self.duration_s = watch, n, mode, duration_s
        self.t_start = time.monotonic()
        self.progress = Progress(
            TextColumn("{task.description}"), BarColumn(), TaskProgressColumn(), TextColumn("{task.fields[t]}")
        )
        self.task = self.progress.add_task("waiting", total=duration_s, t="")
        self.restarts: dict[int, int] = {}  # robot -> restarts of its process, kept by the launcher
        self.notes: list[str] = []  # the launcher's lines on faults, oldest first

    def __rich__(self) -> RenderableType:
        w, m = self.watch, self.watch.latest
        wall = time.monotonic() - self.t_start
        stopped = w.find("stopped")
        if stopped is not None:
            state = f"stopped ({stopped.detail.get('reason', '?')})"
        elif w.find("run-started") is not None:
            state = f"{self.mode} run"
        else:
            state = f"waiting for agents: {len(w.joined())}/{self.n} joined"
        t = m.t if m is not None else 0.0
        done = m.progress * self.duration_s if m is not None and m.progress > 0 else t
        if stopped is not None and stopped.detail.get("reason") == "completed":
            done = self.duration_s
        self.progress.update(self.task, completed=min(done, self.duration_s), description=state, t=f"t = {t:.2f} s")
        head = f"[{wall:6.1f} s]"
        if m is not None:
            head += (
                f" alive {len(m.alive)}/{self.n}  edges {len(m.edges)}  components {m.components}"
                f"  I = {m.I:.3g}  V = {m.V:.3g}"
            )
        parts: list[RenderableType] = [Text(head), self.progress]
        if m is not None:
            table = robot_table if self.n <= SUMMARY_ABOVE else robot_summary
            parts.append(table(m, self.n, self.restarts))
            if m.dropped:
                parts.append(Text(f"dropped messages: {m.dropped}"))
        parts += [Text(f"launcher: {note}") for note in self.notes[-NOTES_SHOWN:]]
        return Group(*parts)


def _state(alive: bool, restarts: int) -> str:
    said = "" if alive else "down"
    if restarts:
        said += f"{' ' if said else ''}restarted x{restarts}"
    return said


def robot_table(m: Metrics, n: int, restarts: dict[int, int] | None = None) -> Table:
    restarts = restarts or {}
    table = Table(box=None, pad_edge=False)
    for col in ("agent", "|e| [m]", "loop [Hz]", "misses", "nbr age [ms]", ""):
        table.add_column(Text(col), justify="right")
    for a in range(1, n + 1):
        key = str(a)
        period = m.loop_period_s.get(key, 0.0)
        table.add_row(
            str(a),
            f"{m.e_norm.get(key, math.nan):.4f}",
            f"{1 / period:.1f}" if period > 0 else "-",
            str(m.deadline_misses.get(key, 0)),
            f"{1e3 * m.nbr_age_max_s.get(key, 0.0):.1f}",
            _state(a in m.alive, restarts.get(a, 0)),
        )
    return table


def robot_summary(m: Metrics, n: int, restarts: dict[int, int] | None = None) -> Table:
    """All robots in a few lines: who is down, the worst |e|, misses, loop rates, data age, restarts."""
    restarts = restarts or {}
    down = sorted(set(range(1, n + 1)) - set(m.alive))
    errors = {int(k): v for k, v in m.e_norm.items() if math.isfinite(v)}
    worst = max(errors, key=errors.__getitem__) if errors else None
    rates = [1 / p for p in m.loop_period_s.values() if p > 0]
    table = Table(box=None, show_header=False, pad_edge=False)
    table.add_column(justify="right")
    table.add_column()
    shown = ", ".join(map(str, down[:10])) + (f" and {len(down) - 10} more" if len(down) > 10 else "")
    table.add_row("robots", f"{len(m.alive)} alive, {len(down)} down" + (f" ({shown})" if down else ""))
    if worst is not None:
        table.add_row("worst |e|", f"{errors[worst]:.4f} m (agent {worst})")
    table.add_row("misses", f"{sum(m.deadline_misses.values())} in all")
    if rates:
        table.add_row("loop", f"median {statistics.median(rates):.1f} Hz, slowest {min(rates):.1f} Hz")
    ages = m.nbr_age_max_s.values()
    table.add_row("nbr age", f"max {1e3 * max(ages, default=0.0):.1f} ms")
    if restarts:
        which = ", ".join(f"{a} x{k}" for a, k in sorted(restarts.items())[:10])
        table.add_row("restarted", which + (f" and {len(restarts) - 10} more" if len(restarts) > 10 else ""))
    return table
