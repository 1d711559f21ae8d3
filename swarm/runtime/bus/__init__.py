"""The transport: the `Bus` interface (api.py), the in-memory bus (memory.py), Zenoh (zenoh_bus.py,
with route keys in routes.py) and the hand-off queues from callbacks to the event loop (handoff.py).

May import: nothing of swarm but itself (it moves bytes by key; it knows no message).
"""

from swarm.runtime.bus.api import Bus, Handle, Inbox, Kind, Publisher, Query, Reply, Sample, key_matches
from swarm.runtime.bus.memory import MemoryBus, MemoryNetwork

__all__ = [
    "Bus",
    "Handle",
    "Inbox",
    "Kind",
    "MemoryBus",
    "MemoryNetwork",
    "Publisher",
    "Query",
    "Reply",
    "Sample",
    "key_matches",
]
