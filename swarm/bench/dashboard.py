"""Dashboard cost: N robots at 50 Hz in realtime, the dashboard's CPU and its lag behind mission time.

swarm bench dashboard [-n 12] [--duration 30] [--json FILE]
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

CLK = os.sysconf("SC_CLK_TCK")


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK


def run(n: int = 12, duration: float = 30.0) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        cmd = [
            sys.executable,
            "-m",
            "swarm.cli",
            "launch",
            "-n",
            str(n),
            "--duration",
            str(duration),
            "--dashboard",
            "--out",
            str(out),
            "--quiet",
        ]
        launch = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        pid = None
        samples: list[tuple[float, float]] = []
        while launch.poll() is None:
            if pid is None:
                for d in Path("/proc").iterdir():
                    if d.name.isdigit():
                        try:
                            c = (d / "cmdline").read_bytes()
                        except OSError:
                            continue
                        if b"agents.dashboard" in c and str(out).encode() in c:
                            pid = int(d.name)
            else:
                try:
                    samples.append((time.monotonic(), _cpu_seconds(pid)))
                except OSError:
                    pass
            time.sleep(0.5)
        launch.communicate()
        log = (out / "logs" / "dashboard.log").read_text()
    # CPU over the steady part (the middle half of the samples)
    mid = samples[len(samples) // 4 : 3 * len(samples) // 4]
    cpu = (mid[-1][1] - mid[0][1]) / (mid[-1][0] - mid[0][0]) if len(mid) > 2 else float("nan")
    m = re.search(r"closed after (\d+) states; lag behind mission time p50 (\d+) ms, max (\d+) ms", log)
    return {
        "benchmark": "dashboard",
        "robots": n,
        "rate_hz": 50,
        "duration_s": duration,
        "dashboard_cpu_fraction_of_one_core": round(cpu, 3),
        "states_logged": int(m.group(1)) if m else None,
        "lag_p50_ms": int(m.group(2)) if m else None,
        "lag_max_ms": int(m.group(3)) if m else None,
    }


def main(argv: list[str]) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="swarm bench dashboard")
    p.add_argument("-n", type=int, default=12)
    p.add_argument("--duration", type=float, default=30.0)
    p.add_argument("--json")
    a = p.parse_args(argv)
    r = run(a.n, a.duration)
    print(json.dumps(r, indent=2))
    if a.json:
        Path(a.json).write_text(json.dumps(r, indent=2) + "\n")
    return 0
