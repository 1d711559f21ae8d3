"""swarm's Python API, the one the CLI uses (docs/api.md): load a scenario, simulate it, launch
it as a formation of processes, read a run back.

    import swarm
    run = swarm.simulate(swarm.load_scenario("thesis-4.3.1", duration_s=5))
    states, edges = run.to_pandas()

May import: everything of swarm below the CLI's wiring (swarm.cli's flags and settings included).
"""

from swarm.api.run import Run, load_run
from swarm.api.running import launch, launch_async, simulate
from swarm.api.scenarios import load_scenario

__all__ = ["Run", "launch", "launch_async", "load_run", "load_scenario", "simulate"]
