"""What an agent node's inbound commands must satisfy before they are used: a reference, a tick, a
control message, a perturbation request (states: swarm/runtime/protocol/admission.py).

Each check returns None (accept) or the drop reason it is counted under. Decoding (well-formed,
right schema, finite numbers) happens before, in admission.Inbound.decode.
"""

from __future__ import annotations

import math

from swarm.runtime.protocol.cadence import MAX_WINDOW
from swarm.runtime.protocol.messages import Control, Perturb, Reference, Tick
from swarm.scenario import Scenario

MODES = ("lockstep", "realtime")
#: Longest period a reference may ask for.
MAX_PERIOD_S = 10.0


def reference_problem(msg: Reference, scenario: Scenario, size: int | None, ids: list[int]) -> str | None:
    """A parsed reference that may not be adopted: other formation size, ids outside it, bad period or mode."""
    if size is not None and scenario.size != size:
        return f"reference revision {msg.revision} has {scenario.size} robots, the running formation {size}"
    if msg.mode not in MODES:
        return f"reference revision {msg.revision} has mode {msg.mode!r}"
    if not (msg.period_s == 0 or 0 < msg.period_s <= MAX_PERIOD_S):
        return f"reference revision {msg.revision} has period {msg.period_s!r} s"
    bad = [i for i in ids if not 1 <= i <= scenario.size]
    if bad and size is not None:
        return f"reference revision {msg.revision} has no robots {bad}"
    return None


def tick_problem(msg: Tick, run: str, expected_k: int, period_s: float) -> str | None:
    """Lockstep: only the supervisor's next tick, on the grid, of this run."""
    if msg.run != run:
        return "foreign_run"
    if msg.k != expected_k:
        return "unexpected_tick"
    if abs(msg.t - msg.k * period_s) > 1e-9 * max(1.0, abs(msg.t)):
        return "off_grid"
    if msg.final - msg.k >= MAX_WINDOW or any(not msg.k < j <= msg.final for j, *_ in msg.later):
        return "bad_window"
    return None


def control_problem(msg: Control, run: str) -> str | None:
    return None if msg.run == run else "foreign_run"


def perturbation_problem(msg: Perturb, now_t: float, end_t: float, max_m: float) -> str | None:
    """A displacement request that is not a plausible disturbance of this run."""
    if math.hypot(msg.dx, msg.dy) > max_m:
        return f"|d| = {math.hypot(msg.dx, msg.dy):.3g} m is above the limit {max_m:g} m"
    if msg.t_apply is not None and not (now_t - 1.0 <= msg.t_apply <= end_t + 1.0):
        return f"t_apply = {msg.t_apply:g} s is outside the run (now {now_t:.3g} s, end {end_t:.3g} s)"
    return None
