"""What a launch ends with: its exit code (summary.json's outcome, at least 1 if a child failed for
good), the summary (rebuilt from the supervisor's stream if it died without one), the failures,
and launcher.json, the launcher's own record."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarm.exceptions import SwarmError
from swarm.runtime.launch.children import Child
from swarm.runtime.launch.plan import Plan
from swarm.runtime.recording.outcome import exit_code
from swarm.runtime.recording.recovery import recover


@dataclass
class LaunchResult:
    returncode: int
    out_dir: Path
    summary: dict[str, Any] | None
    failures: list[str] = field(default_factory=list)
    restarts: list[dict[str, Any]] = field(default_factory=list)  # every exit and restart, in order
    notes: list[str] = field(default_factory=list)  # what the launcher did about faults, for people


@dataclass
class Outcome:
    """How the launch went, as the launcher saw it."""

    aborted: str | None  # why the launcher stopped the run itself
    interrupted: bool  # Ctrl-C or SIGTERM
    history: list[dict[str, Any]]  # the launcher's events
    notes: list[str]  # what it did about faults, for people (recovery adds its line)


def launch_result(plan: Plan, children: list[Child], outcome: Outcome) -> LaunchResult:
    """The result of a launch whose children have all stopped; writes DIR/launcher.json."""
    logs = plan.out_dir / "logs"
    failures = []
    for c in children:
        if c.failed or c.given_up is not None:
            rc = c.proc.returncode if c.proc.returncode is not None else (c.exits[-1] if c.exits else "?")
            failures.append(f"{c.name} exited with {rc} (log: {logs / (c.name + '.log')})")
    summary_path = plan.out_dir / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else None
    if summary is None:
        summary = recovered(plan.out_dir, outcome.notes)
    if outcome.interrupted:
        code = 130
    elif summary is None:
        failures.append("the supervisor wrote no summary.json")
        code = 2
    else:
        code = exit_code(summary)
        if failures and code in (0, 130):  # 130: the launcher itself stopped a run that a failure broke
            code = 1
    result = LaunchResult(code, plan.out_dir, summary, failures, outcome.history, outcome.notes)
    record = {"returncode": code, "restart": plan.restart, "max_restarts": plan.max_restarts,
              "aborted": outcome.aborted, "failures": failures, "events": outcome.history}  # fmt: skip
    try:
        (plan.out_dir / "launcher.json").write_text(json.dumps(record, indent=2) + "\n")
    except OSError as exc:
        failures.append(f"cannot write {plan.out_dir / 'launcher.json'}: {exc.strerror}")
    return result


def recovered(out_dir: Path, notes: list[str]) -> dict[str, Any] | None:
    """The results rebuilt from the supervisor's stream, if it died with one on disk."""
    if not (out_dir / "stream").is_dir():
        return None
    try:
        summary = recover(out_dir)
    except (SwarmError, OSError, ValueError) as exc:
        notes.append(f"the supervisor's stream could not be recovered: {exc}")
        return None
    notes.append("the supervisor wrote no results: rebuilt from its stream on disk (swarm recover)")
    return summary
