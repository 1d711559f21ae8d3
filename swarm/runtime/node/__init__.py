"""The agent node: B robots on the bus (agent.py), one tick of theirs (robots.py and below), the peer
table and neighbour rules (peers.py, reach.py, cells.py), timing drivers (drivers.py), joining.

May import: swarm.core, swarm.scenario, swarm.runtime.{bus, protocol, clock, heap}; never the
supervisor, recording or launch.
"""
