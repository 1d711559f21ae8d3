"""The supervisor node: the formation's virtual centre (reference, ticks or mission clock,
perturbations, lifecycle events) and the intake of every robot's states into the recording.

May import: swarm.core, swarm.scenario, swarm.results, swarm.runtime.{bus, protocol, clock, heap,
recording}; never swarm.runtime.node.
"""
