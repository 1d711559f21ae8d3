"""Shared by the benchmarks: run `swarm launch` and sample its processes' CPU and memory."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

CLK = os.sysconf("SC_CLK_TCK")
PAGE = os.sysconf("SC_PAGE_SIZE")


def machine() -> dict[str, Any]:
    from importlib.metadata import version

    import numpy
    import zenoh  # noqa: F401

    return {
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "numpy": numpy.__version__,
        "eclipse-zenoh": version("eclipse-zenoh"),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }


def _proc_stat(pid: int) -> tuple[float, float]:
    """(cpu seconds, rss MiB) of a process."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    cpu = (int(fields[11]) + int(fields[12])) / CLK
    rss = int(fields[21]) * PAGE / 2**20
    return cpu, rss


def _children(marker: str, kinds: tuple[bytes, ...]) -> list[int]:
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes()
        except OSError:
            continue
        if marker.encode() in cmd and any(k in cmd for k in kinds):
            pids.append(int(d.name))
    return pids


def launch_and_measure(
    args: list[str], out: Path, kinds: tuple[bytes, ...] = (b"agents.robot", b"agents.host"), timeout: float = 1800.0
) -> dict[str, Any]:
    """Run `swarm launch ARGS --out OUT --quiet`; sample the matching children every 0.5 s."""
    cmd = [sys.executable, "-m", "swarm.cli", "launch", *args, "--out", str(out), "--quiet"]
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    first: dict[int, tuple[float, float]] = {}
    last: dict[int, tuple[float, float, float]] = {}
    while proc.poll() is None:
        if time.monotonic() - t0 > timeout:
            proc.kill()
            break
        for pid in _children(str(out), kinds):
            try:
                cpu, rss = _proc_stat(pid)
            except OSError:
                continue
            now = time.monotonic()
            first.setdefault(pid, (now, cpu))
            last[pid] = (now, cpu, rss)
        time.sleep(0.5)
    output = proc.communicate()[0]
    wall = time.monotonic() - t0
    cpu_frac = [(last[p][1] - first[p][1]) / (last[p][0] - first[p][0]) for p in last if last[p][0] - first[p][0] > 1.0]
    rss_mib = [last[p][2] for p in last]
    summary_path = out / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    return {
        "returncode": proc.returncode,
        "wall_s": wall,
        "processes": len(last),
        "cpu_fraction_per_process": sum(cpu_frac) / len(cpu_frac) if cpu_frac else float("nan"),
        "rss_mib_per_process": sum(rss_mib) / len(rss_mib) if rss_mib else float("nan"),
        "summary": summary,
        "output_tail": output[-2000:],
    }


def write(result: dict[str, Any], path: str | None) -> None:
    text = json.dumps(result, indent=2)
    print(text)
    if path:
        Path(path).write_text(text + "\n")


def sample_state(**fields: Any) -> Any:
    """A realistic AgentState (every field set) for payload sizes and timings; fields override."""
    from swarm.runtime.messages import AgentState

    base: dict[str, Any] = dict(
        agent=7, seq=123456, tick=4321, t=86.42, x=1.234, y=-2.345, theta=0.5, e_x=0.01, e_y=-0.02,
        theta_e=0.003, v=0.3, omega=-0.1, input_tick=4321, neighbours=[1, 2, 3, 4], candidates=[1, 2, 3, 4],
        loop_period_s=0.02, nbr_age_max_s=0.02, sent_at=86.4201, rx_latency_p50_s=0.0003, rx_latency_p99_s=0.002,
        rx_rate_hz=250.0, nbr_age_p99_s=0.02, mode="realtime",
    )  # fmt: skip
    return AgentState(**(base | fields))
