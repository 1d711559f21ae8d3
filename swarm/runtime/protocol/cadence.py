"""Every rate and limit both ends of the wire share: how often an agent logs its states to the
supervisor, when it also puts view states for observers, how long a lockstep peer is waited for,
how many ticks one Tick may grant. The agent node, the supervisor and the dashboard read them
here, so none of them imports another's modules to agree on a number.
"""

from __future__ import annotations

import math

#: Lockstep: the most ticks one Tick may grant.
MAX_WINDOW = 4096
#: Lockstep: a peer whose tick-k state has not come within max(these, 10x the slowest wait so far)
#: is not waited for on that tick (the supervisor's tick timeout has the same defaults).
PEER_TIMEOUT_S = 2.0
PEER_TIMEOUT_PERIODS = 100
#: Lockstep: a robot's states go to the supervisor in a StateLog every this many ticks, or sooner
#: (LOG_S of wall time since the last, the end of a granted window, the end of the run).
LOG_TICKS = 64
LOG_S = 0.02
#: Realtime: the states go to the supervisor in a StateLog this often (a few per log, not one
#: message per state), and in larger formations less often (realtime_log_interval).
LOG_REALTIME_S = 0.25
#: Realtime: the desired states are evaluated for this many ticks ahead at once.
DESIRED_AHEAD = 64
#: Realtime: past this many robots the log interval grows with the formation, so the supervisor
#: takes in at most ~1000 logs a second (each a Zenoh callback on its receive threads).
LOG_FORMATION = 250
LOG_REALTIME_MAX_S = 1.0
#: Realtime: states an observer (the dashboard) takes in per second at most. Past it (robots x
#: rate) each robot also puts every n-th of its states on its view key (Keys.view), the ticks
#: staggered by id, and observers subscribe to those instead of every state (or of the robots'
#: state logs: 8 MB/s at a thousand robots, against 0.9 MB/s of view states).
VIEW_BUDGET_HZ = 2000.0


def realtime_log_interval(robots: int) -> float:
    """Seconds between a robot's StateLogs in realtime: LOG_REALTIME_S up to LOG_FORMATION robots,
    then proportionally more, at most LOG_REALTIME_MAX_S (1 s at a thousand robots)."""
    return min(LOG_REALTIME_MAX_S, LOG_REALTIME_S * max(1.0, robots / LOG_FORMATION))


def lockstep_log_interval(robots: int) -> float:
    """Seconds (of wall time) between a robot's StateLogs in lockstep, at most: LOG_S, or in larger
    formations enough that the supervisor takes in ~LOG_FORMATION * 4 logs a second (1 s at a
    thousand robots: per-tick logs of 1000 robots kept its Zenoh receive threads at a third of a
    core). LOG_TICKS and the end of each granted window still flush sooner."""
    return max(LOG_S, min(LOG_REALTIME_MAX_S, robots / (4 * LOG_FORMATION)))


def view_stride(robots: int, period_s: float, mode: str) -> int:
    """Every n-th state of each robot to its view key: 1 (no view: observers take every state) in
    lockstep and up to VIEW_BUDGET_HZ states a second; past it the n that brings robots / period_s
    / n under it."""
    if mode != "realtime" or period_s <= 0:
        return 1
    return max(1, math.ceil(robots / period_s / VIEW_BUDGET_HZ - 1e-9))
