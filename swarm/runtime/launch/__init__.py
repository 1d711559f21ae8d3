"""`swarm launch`: the plan of processes (plan.py), the machine's resources (resources.py), the
launcher that starts and restarts them (launcher.py; its children.py and result.py) and the live
status table (status.py).

May import: everything of the runtime but node and supervisor internals (they are processes it starts).
"""
