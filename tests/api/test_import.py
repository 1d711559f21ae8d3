"""`import swarm` stays light: the API loads on first use, and nothing of Zenoh, Rerun or pandas
comes with the bare import (a fresh interpreter, hence a process)."""

from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.mark.process
def test_import_swarm_loads_the_api_only_when_used() -> None:
    code = (
        "import sys, swarm\n"
        "heavy = ('zenoh', 'rerun', 'pandas', 'matplotlib', 'swarm.api')\n"
        "print(sorted(m for m in heavy if m in sys.modules))\n"
        "print(swarm.simulate.__module__, swarm.Run.__name__, 'load_run' in dir(swarm))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.splitlines() == ["[]", "swarm.api.running Run True"], out
