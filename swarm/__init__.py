"""swarm: formation control of nonholonomic mobile robots, centralised or over Zenoh.

Data flow of one control tick (the same in the simulator and in every agent):
reference (swarm.reference) -> own errors (swarm.errors) -> neighbours' errors (swarm.graph)
-> law (swarm.laws) -> actuator limits and plant (swarm.plant) -> publish / record.
"""

__version__ = "0.1.0"
