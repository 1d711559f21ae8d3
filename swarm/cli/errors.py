"""How every swarm command ends on an error it expects: one line on stderr, exit code 2.

A SwarmError (a bad option, scenario or condition) and Zenoh's refusals (a port in use, an
endpoint that does not parse) are expected; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import re
import sys

import zenoh

from swarm.exceptions import ConditionError, SwarmError

#: The exit code of an expected error (bad options, a refused scenario, Zenoh's refusals).
BAD_OPTIONS = 2


def as_swarm_error(exc: BaseException) -> SwarmError | None:
    """Zenoh's refusals (a port in use, an endpoint that does not parse) as one-line SwarmErrors."""
    if isinstance(exc, SwarmError):
        return exc
    if isinstance(exc, zenoh.ZError):
        return SwarmError("Zenoh: " + re.sub(r" at \S+\.rs:\d+\.?", "", str(exc)))
    return None


def one_line(error: BaseException) -> str:
    """An error's message as one line (a scenario's may list several fields); a condition's
    listing keeps its lines, which each name a failing condition with its numbers."""
    text = str(error)
    return text if isinstance(error, ConditionError) else "; ".join(t.strip() for t in text.splitlines() if t.strip())


def exit_on_error(prog: str, exc: Exception) -> int:
    """`prog: the error in one line` on stderr and exit code 2 for an expected error (as_swarm_error);
    anything else is raised again, traceback and all. Call it from an `except Exception` block."""
    error = as_swarm_error(exc)
    if error is None:
        raise exc
    print(f"{prog}: {one_line(error)}", file=sys.stderr)
    return BAD_OPTIONS
