"""The garbage collector in a node: what it allocated to set up stays out of the collector's scans.

A node's set-up (the scenario, plans, the peers and handles of a thousand robots) leaves hundreds
of thousands of long-lived objects the cyclic collector walks on every full collection: measured on
`swarm launch demo-lattice -n 1000 --hosts 2 --cell 1.0` at 20 Hz, 18 full collections of ~0.1 s in
each host (two ticks lost each time) and 20 of ~0.22 s in the supervisor over a 30 s run. Collected
once and frozen (gc.freeze) when the run starts, those objects are still freed by reference counting
when dropped; only the cycles among them would outlive the node, and there are none to speak of.
Then the collector runs less often (THRESHOLDS).
"""

from __future__ import annotations

import gc

#: Young collections every 20 000 allocations (not 700), older ones every 20 of the younger: a tick
#: allocates thousands of short-lived objects that reference counting frees anyway, and what lives
#: on (the recorder's series) is then scanned fewer times. Measured on `swarm launch demo-lattice
#: -n 1000 --hosts 8 --cell 1.0 --mode lockstep --duration 10` (gc.callbacks timing each pass):
#: each host 0.35 -> 0.12 s in young and middle collections, the supervisor 1.17 -> 0.60 s in all.
THRESHOLDS = (20_000, 20, 20)


def settle() -> None:
    """Collect once, then move every object alive now out of the collector's generations."""
    gc.collect()
    gc.freeze()
    gc.set_threshold(*THRESHOLDS)
