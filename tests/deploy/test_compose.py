"""The compose file brought up for real with Podman and podman-compose, checked from the host.

The base image is built locally (deploy/build-base-image.sh, no registry); the test installs
Debian's podman, podman-compose, runc, debootstrap and docker-compose (for `config -q`) when
missing and it runs as root. It always tears the project down.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest
import zenoh

from swarm.runtime.bus.zenoh_bus import zenoh_config
from swarm.runtime.protocol.messages import Decoder, Metrics

pytestmark = pytest.mark.process

REPO = Path(__file__).resolve().parents[2]
COMPOSE = str(REPO / "deploy" / "docker-compose.yml")
PROJECT = f"swarmtest{os.getpid()}"
PACKAGES = ["podman", "podman-compose", "runc", "debootstrap", "uidmap", "slirp4netns", "fuse-overlayfs"]


def ensure_tools() -> None:
    missing = [t for t in ("podman", "podman-compose", "debootstrap", "docker-compose") if shutil.which(t) is None]
    if not missing:
        return
    if os.geteuid() != 0:
        pytest.fail(f"{missing} missing and not root: apt-get install {' '.join(PACKAGES)} docker-compose")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    subprocess.run(["apt-get", "update", "-qq"], env=env, capture_output=True, timeout=600)
    subprocess.run(
        ["apt-get", "install", "-y", "-qq", *PACKAGES], env=env, check=True, capture_output=True, timeout=1200
    )
    subprocess.run(
        ["apt-get", "install", "-y", "-qq", "--no-install-recommends", "docker-compose"],
        env=env,
        check=True,
        capture_output=True,
        timeout=1200,
    )


def run(cmd: list[str], env: dict[str, str], timeout: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, env=env, cwd=REPO, capture_output=True, text=True, timeout=timeout)


def latest_metrics(seconds: float) -> Metrics | None:
    dec = Decoder(Metrics)
    got: list[Metrics] = []
    with zenoh.open(zenoh_config(None, ["tcp/127.0.0.1:17447"], [], mode="client")) as s:
        sub = s.declare_subscriber(
            "swarm/demo/metrics", lambda smp: got.append(dec.decode(bytes(smp.payload.to_bytes())))
        )
        time.sleep(seconds)
        sub.undeclare()
    return got[-1] if got else None


def test_compose_file_runs_for_real_with_podman(tmp_path: Path) -> None:
    ensure_tools()
    check = subprocess.run(["docker-compose", "-f", COMPOSE, "config", "-q"], capture_output=True, text=True)
    assert check.returncode == 0, check.stderr
    conf = subprocess.run(
        ["bash", str(REPO / "deploy/podman.conf.sh"), str(tmp_path / "containers.conf")],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    env = {**os.environ, "CONTAINERS_CONF": conf, "SWARM_DURATION": "90"}
    base = run(["bash", str(REPO / "deploy/build-base-image.sh")], env, 1200)
    assert base.returncode == 0, base.stdout + base.stderr
    image = run(["podman", "build", "-q", "-f", "deploy/Dockerfile", "-t", "localhost/swarm:latest", "."], env, 1200)
    assert image.returncode == 0, image.stdout[-3000:] + image.stderr[-3000:]
    try:
        up = run(["podman-compose", "-p", PROJECT, "-f", COMPOSE, "up", "-d"], env, 300)
        assert up.returncode == 0, up.stdout[-3000:] + up.stderr[-3000:]
        deadline = time.monotonic() + 150
        m = None
        while time.monotonic() < deadline:
            m = latest_metrics(2.0)
            formed = m is not None and m.e_norm and max(m.e_norm.values()) < 0.1 and m.I < 0.05
            if m and m.alive == [1, 2, 3, 4, 5, 6] and m.t > 10 and formed:
                break
        else:
            logs = run(["podman-compose", "-p", PROJECT, "-f", COMPOSE, "logs"], env, 120)
            pytest.fail(f"formation did not converge; last metrics {m}\n{logs.stdout[-4000:]}")
    finally:
        down = run(["podman-compose", "-p", PROJECT, "-f", COMPOSE, "down", "-v"], env, 300)
        left = run(["podman", "ps", "-a", "--filter", f"label=io.podman.compose.project={PROJECT}", "-q"], env, 60)
        assert down.returncode == 0 and left.stdout.strip() == "", down.stderr + left.stdout
