"""The Rerun dashboard: a recording read back, a real viewer headless, SIGTERM, and run reports."""

from __future__ import annotations

import collections
import contextlib
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from swarm.runtime.bus.zenoh_bus import ZenohBus, zenoh_config
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import Decoder, Dropped, Event

from .harness import PY, Formation, run_swarm

pytestmark = pytest.mark.process

RERUN = str(Path(sys.executable).parent / "rerun")
DURATION = 6.0  # thesis-4.3.1 with its perturbation of robot 1 moved from t = 25 s to PERTURB_T
PERTURB_T = 5.0
DT = 0.002


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    from swarm.scenario import load_scenario

    tmp = tmp_path_factory.mktemp("dash")
    out, rrd = tmp / "run", tmp / "X.rrd"
    s = load_scenario("thesis-4.3.1")
    scenario = tmp / "thesis-4.3.1-short.json"
    scenario.write_text(
        s.replace(perturbations=[s.perturbations[0].model_copy(update={"t_s": PERTURB_T})]).model_dump_json()
    )
    proc = run_swarm(
        "launch",
        str(scenario),
        "--mode",
        "lockstep",
        "--duration",
        str(DURATION),
        "--dashboard",
        "--save",
        str(rrd),
        "--out",
        str(out),
        "--quiet",
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out, rrd


def read_rrd(path: Path) -> tuple[collections.Counter[str], dict[str, list[float]], list[str]]:
    import rerun.chunk as rc

    reader = rc.RrdReader(path)
    (store,) = reader.recordings()
    rows: collections.Counter[str] = collections.Counter()
    times: dict[str, list[float]] = collections.defaultdict(list)
    texts: list[str] = []
    for chunk in reader.stream(store=store):
        if "mission_time" not in chunk.timeline_names:
            continue
        rows[chunk.entity_path] += chunk.num_rows
        batch = chunk.to_record_batch()
        ns = batch.column("mission_time").cast("int64").to_numpy(zero_copy_only=False)
        times[chunk.entity_path] += (ns / 1e9).tolist()
        if chunk.entity_path == "/events":
            for x in batch.column("TextLog:text").to_pylist():
                texts += [str(v) for v in x] if isinstance(x, list) else [str(x)]
    return rows, times, texts


def test_recording_has_every_tick_of_every_robot_and_the_perturbation(recorded: tuple[Path, Path]) -> None:
    _, rrd = recorded
    verify = subprocess.run([RERUN, "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stdout + verify.stderr
    rows, times, texts = read_rrd(rrd)
    ticks = int(round(DURATION / DT)) + 1
    for i in (1, 2, 3):
        for entity in (
            f"/plane/robots/{i}",
            f"/plane/trails/actual/{i}",
            f"/plane/trails/desired/{i}",
            f"/errors/e_x/{i}",
            f"/errors/e_y/{i}",
        ):
            assert rows[entity] == ticks, (entity, rows[entity], ticks)
        assert min(times[f"/plane/robots/{i}"]) == pytest.approx(0.0)
        assert max(times[f"/plane/robots/{i}"]) == pytest.approx(DURATION)
    for entity in ("/plane/graph", "/plane/centre", "/coordination/sigma_max", "/metrics/I", "/metrics/V"):
        assert rows[entity] > 0, entity
    perturbations = [t for t in texts if t.startswith("perturbation [1]")]
    assert perturbations and "dx_m=1.0" in perturbations[0]
    assert any(t.startswith("edge-added [1, 2]") for t in texts)


def ensure_software_vulkan() -> None:
    """The headless viewer renders on the CPU through Mesa's software Vulkan driver."""
    if list(Path("/usr/share/vulkan/icd.d").glob("lvp_icd*.json")):
        return
    if os.geteuid() != 0 or shutil.which("apt-get") is None:
        pytest.fail("Debian's mesa-vulkan-drivers is needed for the headless viewer test: apt-get install it")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    subprocess.run(["apt-get", "update", "-qq"], check=False, env=env, capture_output=True, timeout=600)
    subprocess.run(
        ["apt-get", "install", "-y", "-qq", "mesa-vulkan-drivers"],
        check=True,
        env=env,
        capture_output=True,
        timeout=900,
    )


def test_real_viewer_loads_the_recording_and_renders_the_plane(recorded: tuple[Path, Path], tmp_path: Path) -> None:
    import matplotlib.image as mpimg
    import rerun.experimental as rx

    ensure_software_vulkan()
    _, rrd = recorded
    viewer = rx.ViewerClient.spawn(headless=True, port=19000 + os.getpid() % 1000, executable_path=RERUN)
    try:
        viewer.open(str(rrd))
        viewer.set_time("mission_time", duration=DURATION, play_state="paused")
        time.sleep(1.0)
        state = viewer.get_state()
        assert {v.name for v in state.views} >= {"Formation (x, y) [m]", "Events", "tracking error e_x [m]"}
        for view in state.views:
            assert view.reports == [], (view.name, view.reports)
        shot = tmp_path / "dashboard.png"
        viewer.save_screenshot(str(shot))
        plane = next(v for v in state.views if v.view_class == "2D")
        png = viewer.take_screenshot(plane.view_id)
    finally:
        viewer.quit()
    assert shot.stat().st_size > 10_000
    img = mpimg.imread(io.BytesIO(png), format="png")[..., :3]
    background = np.median(img.reshape(-1, 3), axis=0)
    drawn = np.abs(img - background).sum(axis=-1) > 0.15
    assert drawn.mean() > 0.01, f"only {drawn.mean():.4f} of the plane view is drawn"


def test_report_writes_figures_and_summary(recorded: tuple[Path, Path]) -> None:
    out, _ = recorded
    proc = run_swarm("report", str(out))
    assert proc.returncode == 0, proc.stderr
    for name in (
        "paths.png",
        "tracking_errors.png",
        "coordination_errors.png",
        "index_I.png",
        "lyapunov_V.png",
        "edges.png",
        "report.md",
    ):
        assert (out / "report" / name).stat().st_size > (500 if name == "report.md" else 1000), name
    text = (out / "report" / "report.md").read_text()
    assert f"perturbations at t = {PERTURB_T:g} s" in text and "![paths](paths.png)" in text
    bad = run_swarm("report", str(out / "nowhere"))
    assert bad.returncode == 2 and "not a run directory" in bad.stderr


class Lifecycle:
    """The formation's events key, subscribed before anything is started: what the run went through."""

    def __init__(self, f: Formation) -> None:
        self.bus = ZenohBus(zenoh_config(None, [f.endpoint], []))
        self.inbox = self.bus.inbox(Keys(f.formation).events)
        self.decoder = Decoder(Event)
        self.seen: list[Event] = []

    def wait(
        self, ok: Callable[[Event], bool], timeout_s: float, fallback: Callable[[], bool] = lambda: False
    ) -> Event | None:
        """The first event with ok(event); None if fallback() said the moment has come another way."""
        deadline = time.monotonic() + timeout_s
        while True:
            for s in self.inbox.drain():
                with contextlib.suppress(Dropped):
                    self.seen.append(self.decoder.decode(s.payload))
            for ev in self.seen:
                if ok(ev):
                    return ev
            if fallback():
                return None
            assert time.monotonic() < deadline, [e.kind for e in self.seen]
            time.sleep(0.1)


def test_dashboard_file_is_valid_after_sigterm(tmp_path: Path) -> None:
    f = Formation(tmp_path, "demo-switching", "realtime", duration=30.0, formation="demo")
    rrd = tmp_path / "live.rrd"
    events = Lifecycle(f)
    try:
        dash = f.start(
            "dashboard",
            [PY, "-m", "agents.dashboard", "--connect", f.endpoint, "--formation", "demo", "--save", str(rrd)],
        )
        ready = events.wait(lambda e: e.kind == "ready" and e.detail.get("who") == "dashboard", 60)
        assert ready is not None
        for i in range(1, 7):
            f.start_agent(i)
        # The supervisor announces Event(kind="run-started"); until every supervisor does, its log line counts too.
        events.wait(lambda e: e.kind == "run-started", 60, fallback=lambda: "run starts" in f.log("supervisor"))
        time.sleep(3.0)
        dash.send_signal(signal.SIGTERM)
        assert dash.wait(30) == 0, f.log("dashboard")
    finally:
        events.bus.close()
        f.stop()
    verify = subprocess.run([RERUN, "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stdout + verify.stderr
    rows, _, _ = read_rrd(rrd)
    assert rows["/plane/robots/1"] > 50


def test_no_display_and_no_sink_saves_to_a_file_and_says_where(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.Popen(
        [PY, "-m", "agents.dashboard", "--formation", "nobody", "--connect", "tcp/127.0.0.1:1"],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    said = "no display and no sink chosen: recording to runs/dashboard-nobody.rrd"
    assert proc.stdout is not None
    lines = []
    for line in proc.stdout:  # until it says where it records (starting takes seconds under load)
        lines.append(line)
        if said in line:
            break
    proc.send_signal(signal.SIGINT)
    rest, _ = proc.communicate(timeout=30)
    out = "".join(lines) + rest
    assert said in out, out
    assert (tmp_path / "runs" / "dashboard-nobody.rrd").exists()
    json.dumps(out)  # printable
