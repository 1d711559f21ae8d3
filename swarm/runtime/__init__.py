"""The distributed runtime, one subpackage per room: bus (transport), protocol (the wire and its
admission), node (the agent), supervisor, recording, launch; clock.py is the one clock every wait
goes through, heap.py the nodes' garbage-collector settings.

Control laws stay in swarm.core; this package only moves data and keeps time.
"""
