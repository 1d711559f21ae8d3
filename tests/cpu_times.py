"""A pytest plugin that measures each test's CPU (process_time over setup, call and teardown), the
figure that stays comparable on a loaded machine, where wall time does not:

    SWARM_CPU_TIMES=cpu.tsv python -m pytest -p tests.cpu_times -n 2 -m "not process"

appends "cpu_s<TAB>wall_s<TAB>test id" lines to the file (each xdist worker its own tests);
`sort -rn cpu.tsv | head` gives the heaviest, `awk '{s += $1} END {print s}' cpu.tsv` the total.
"""

from __future__ import annotations

import os
import time
from collections.abc import Generator

import pytest


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> Generator[None, None, None]:
    cpu, wall = time.process_time(), time.perf_counter()
    yield
    out = os.environ.get("SWARM_CPU_TIMES")
    if out:
        with open(out, "a") as f:
            f.write(f"{time.process_time() - cpu:.3f}\t{time.perf_counter() - wall:.3f}\t{item.nodeid}\n")
