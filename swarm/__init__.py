"""swarm: formation control of nonholonomic mobile robots, centralised or over Zenoh.

The Python API (swarm/api, docs/api.md): ``swarm.load_scenario``, ``swarm.simulate``,
``swarm.launch`` / ``swarm.launch_async``, ``swarm.load_run`` and the ``swarm.Run`` they give.
They are loaded on first use, so ``import swarm`` stays light.

Data flow of one control tick (the same in the simulator and in every agent):
reference (swarm.core.reference) -> own errors (swarm.core.errors) -> neighbours' errors (swarm.core.graph)
-> law (swarm.core.laws) -> actuator limits and plant (swarm.core.plant) -> publish / record.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:
    from swarm.api import Run, launch, launch_async, load_run, load_scenario, simulate
    from swarm.scenario import Scenario

#: What `swarm.<name>` loads on first use: name -> module.
_API = {
    "Run": "swarm.api",
    "launch": "swarm.api",
    "launch_async": "swarm.api",
    "load_run": "swarm.api",
    "load_scenario": "swarm.api",
    "simulate": "swarm.api",
    "Scenario": "swarm.scenario",
}

__all__ = ["Run", "Scenario", "__version__", "launch", "launch_async", "load_run", "load_scenario", "simulate"]


def __getattr__(name: str) -> Any:
    if name in _API:
        import importlib

        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'swarm' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_API})
