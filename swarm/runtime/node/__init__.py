"""The agent node: B robots on the bus (agent.py), one tick of theirs (robots.py: states in inlet.py
-> own error, law, plant fleet.py -> states out outlet.py, states.py; the realtime and lockstep
ticks realtime.py, lockstep.py with barrier.py; every bus handle wiring.py), the peer table and
neighbour rules (peers.py, reach.py, cells.py), timing drivers (drivers.py), joining.

May import: swarm.core, swarm.scenario, swarm.runtime.{bus, protocol, clock, heap}; never the
supervisor, recording or launch.
"""
