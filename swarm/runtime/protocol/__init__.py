"""What crosses the wire: messages (messages.py), keys (keys.py), what a reference means to a node
(formation.py), the rates and limits both ends share (cadence.py), and the checks every inbound
message passes before anyone uses it (admission.py; the commands' checks trust.py; the
supervisor's layer intake.py).

May import: swarm.core, swarm.scenario; of the runtime only swarm.runtime.bus and swarm.runtime.clock.
"""
