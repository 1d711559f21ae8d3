import os
import shutil
import subprocess
import tempfile
from typing import Any, NoReturn

import pytest
import zenoh
from hypothesis import HealthCheck, settings

# One BLAS thread per test process, set before numpy loads (no import above loads it), and inherited
# by the processes the process tests start: the suite already runs one test per core, and OpenBLAS's
# extra threads only spin against it (on a loaded 2-core machine a 1000x1000 eigvalsh cost ~4 CPU-s
# with two threads, 0.15 CPU-s with one). The laws' small arrays never reach OpenBLAS's threaded paths.
for _blas in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_blas, "1")

# Derandomized by default: the suite runs the same examples on every machine, so its time and
# verdict do not depend on the draw (a random pure-coordination example once kept the continuous
# simulator at rtol 1e-12 busy for over 15 minutes on a loaded machine). SWARM_HYPOTHESIS_EXPLORE=1
# draws new examples, to look for counterexamples.
settings.register_profile(
    "swarm",
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=not os.environ.get("SWARM_HYPOTHESIS_EXPLORE"),
)
settings.load_profile("swarm")


@pytest.fixture(autouse=True)
def _processes_only_where_marked(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    """A test not marked `process` runs beside another on the other core (`-n 2 -m "not process"`):
    it must not start a Python process or open a real Zenoh session, whose timing the other test
    would load. Either fails it here, naming the marker."""
    if request.node.get_closest_marker("process") is not None:
        return
    where = request.node.nodeid

    def refused(what: str) -> NoReturn:
        raise RuntimeError(f"{where} {what}: mark it @pytest.mark.process (pyproject.toml) or use the in-memory bus")

    popen_init = subprocess.Popen.__init__

    def guarded_popen(self: subprocess.Popen[Any], args: Any, *rest: Any, **kw: Any) -> None:
        argv = [args] if isinstance(args, str | bytes | os.PathLike) else list(args)
        if argv and os.path.basename(os.fsdecode(argv[0])).startswith("python"):
            refused(f"starts {' '.join(map(os.fsdecode, argv[:4]))}")
        popen_init(self, args, *rest, **kw)

    def guarded_open(*args: Any, **kw: Any) -> NoReturn:
        refused("opens a Zenoh session")

    monkeypatch.setattr(subprocess.Popen, "__init__", guarded_popen)
    monkeypatch.setattr(zenoh, "open", guarded_open)


#: A directory of this test run, for tests/core/helpers.once_per_run (xdist's workers inherit it).
SHARED_RUN_DIR = "TESTS_SHARED_RUN_DIR"
_made: list[str] = []


def pytest_configure(config: pytest.Config) -> None:
    if not hasattr(config, "workerinput") and SHARED_RUN_DIR not in os.environ:  # before workers start
        _made.append(tempfile.mkdtemp(prefix="swarm-tests-"))
        os.environ[SHARED_RUN_DIR] = _made[0]


def pytest_unconfigure(config: pytest.Config) -> None:
    for path in _made:
        shutil.rmtree(path, ignore_errors=True)
        os.environ.pop(SHARED_RUN_DIR, None)
