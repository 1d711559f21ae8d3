"""How a run ended, said honestly, and the exit code that follows from it.

summary["runtime"]["stopped"] is one of
    completed    the mission ran to its end with every agent present throughout
    degraded     it ran to its end, but agents were away for a while (runtime["lost"] says who,
                 when and for how long), missing from the start of an adopted run, or halted
                 because their law failed (a "law_failed" event; in runtime["lost"] with
                 "law_failed": true and back_t None: a halted robot does not come back)
    aborted      it did not run to its end: a supervisor error, every agent gone, agents that never
                 joined, or a supervisor that died (a recording rebuilt by `recover`)
    interrupted  stopped by a signal (Ctrl-C, SIGTERM), whoever was present
Presence keeps who was away; it is rebuilt from the recorded events the same way (`from_events`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

STOPPED = ("completed", "degraded", "aborted", "interrupted")
EXIT_CODES = {"completed": 0, "degraded": 1, "aborted": 2, "interrupted": 130}

#: Events that mark an agent away from the run, and back in it (after the run started).
AWAY = ("agent-left", "agent-dropped")
BACK = ("agent-joined", "agent-resumed")
#: Events that start the run (a fresh one, or a formation adopted by a new supervisor).
STARTS = ("run-started", "supervisor-adopted")
#: The event of a robot halted because its law raised or returned non-finite inputs.
LAW_FAILED = "law_failed"


def outcome(requested: str, ran_to_end: bool, lost: list[dict[str, Any]]) -> str:
    """The `stopped` of a run: `requested` is "interrupted", "aborted" or "completed" (what the
    supervisor was told or ran into); lost agents turn a completed run into a degraded one."""
    if requested == "interrupted":
        return "interrupted"
    if requested == "aborted" or not ran_to_end:
        return "aborted"
    return "degraded" if lost else "completed"


def exit_code(summary: Mapping[str, Any]) -> int:
    """0 completed, 1 degraded, 2 aborted (or no verdict at all), 130 interrupted."""
    runtime = summary.get("runtime")
    stopped = runtime.get("stopped") if isinstance(runtime, Mapping) else None
    return EXIT_CODES.get(str(stopped), 2)


class Presence:
    """Which agents are away from the run since when, and the gaps of those that came back."""

    def __init__(self) -> None:
        self.away: dict[int, float] = {}
        self.gaps: list[tuple[int, float, float]] = []
        self.failed: dict[int, float] = {}  # agent -> when its law failed (halted for good)

    def law_failed(self, agent: int, t: float) -> bool:
        """Agent's law failed at t (it is halted); True the first time."""
        if agent in self.failed:
            return False
        self.failed[agent] = t
        return True

    def left(self, agent: int, t: float) -> bool:
        """Agent went away at mission time t; True if it was present."""
        if agent in self.away:
            return False
        self.away[agent] = t
        return True

    def back(self, agent: int, t: float) -> bool:
        """Agent is back at t; True if it was away."""
        if agent not in self.away:
            return False
        self.gaps.append((agent, self.away.pop(agent), t))
        return True

    def lost(self, end_t: float) -> list[dict[str, Any]]:
        """runtime["lost"]: every absence, in order; one still going at the end has back_t None."""
        rows: list[tuple[int, float, float | None]] = [(a, left, back) for a, left, back in self.gaps]
        rows += [(a, left, None) for a, left in self.away.items()]
        rows.sort(key=lambda r: (r[1], r[0]))
        out: list[dict[str, Any]] = [
            {"agent": a, "left_t": left, "back_t": back, "gap_s": max(0.0, (end_t if back is None else back) - left)}
            for a, left, back in rows
        ]
        out += [
            {"agent": a, "left_t": t, "back_t": None, "gap_s": max(0.0, end_t - t), "law_failed": True}
            for a, t in sorted(self.failed.items(), key=lambda item: (item[1], item[0]))
        ]
        return out

    @classmethod
    def from_events(cls, events: Iterable[Mapping[str, Any]]) -> Presence:
        """The presence the supervisor kept, from its events (those before the run started do not count;
        a "supervisor-adopted" event names the agents present at adoption, back if they were away,
        and those absent, in "absent")."""
        p, started = cls(), False
        for ev in events:
            kind, t = ev.get("kind"), float(ev.get("t", 0.0))
            if kind in STARTS:
                started = True
                for a in ev.get("agents", ()) if kind == "supervisor-adopted" else ():
                    p.back(int(a), t)
                for a in ev.get("absent", ()):
                    p.left(int(a), t)
            elif kind == "stopped":
                break
            elif started and kind in AWAY:
                for a in ev.get("agents", ()):
                    p.left(int(a), t)
            elif started and kind in BACK:
                for a in ev.get("agents", ()):
                    p.back(int(a), t)
            elif kind == LAW_FAILED:
                for a in ev.get("agents", ()):
                    p.law_failed(int(a), t)
        return p


__all__ = ["AWAY", "BACK", "EXIT_CODES", "LAW_FAILED", "STARTS", "STOPPED", "Presence", "exit_code", "outcome"]
