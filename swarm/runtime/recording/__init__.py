"""A run on disk: the recording on the tick grid (recorder.py), the crash-safe stream (stream.py),
sparse neighbour listings (listings.py), recovery of a cut run (recovery.py) and the run's outcome.

May import: swarm.core, swarm.scenario, swarm.results, swarm.runtime.protocol; never a node.
"""
