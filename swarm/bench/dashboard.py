"""Dashboard cost: its CPU and its lag behind mission time, and what it costs the robots.

swarm bench dashboard [-n 12] [--duration 30] [--json FILE]
swarm bench dashboard --large [--duration 20] [--json FILE]

Default: N robot processes at 50 Hz (the switching demo) with the dashboard. --large: the README's
`swarm launch demo-lattice -n 1000 --hosts 8 --cell 1.0` at 20 Hz, run twice in this invocation,
without the dashboard and then with it, so that the robots' deadline misses with the dashboard
have a same-run yardstick (this shared machine's figures drift from run to run).

The dashboard's CPU is taken over the run itself, from the supervisor's "run-started" event to its
"stopped" event as they arrive here (launch and joining excluded); its lag and the states it drew
and skipped are what it reports when it closes.

No raw baseline: plain Zenoh has no dashboard to compare its CPU and lag with.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path
from typing import Any

from swarm.bench.common import cpu_fraction, launch_and_measure, loop_stats, machine, write

_CLOSED = re.compile(
    r"closed after (\d+) states(?: \((\d+) more not drawn: decimated\))?"
    r"(?:; lag behind mission time p50 (\d+) ms, max (\d+) ms)?"
)
LARGE = ["demo-lattice", "-n", "1000", "--hosts", "8", "--cell", "1.0"]


def _launch(args: list[str], dashboard: bool) -> dict[str, Any]:
    """One launch; the robots' loop figures, and the dashboard's if it ran."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        kinds = ("agents.dashboard",) if dashboard else ("agents.robot", "agents.host")
        r = launch_and_measure([*args, *(["--dashboard"] if dashboard else [])], out, kinds=kinds)
        log = out / "logs" / "dashboard.log"
        m = _CLOSED.search(log.read_text()) if dashboard and log.exists() else None
    start, end = r["run_window"]
    cpus = [cpu_fraction(s, start, end) for s in r["samples"].values()]
    stats = loop_stats(r["summary"])
    point: dict[str, Any] = {
        "dashboard": dashboard,
        "run_s": round(r["run_s"], 2),
        "stopped": r["summary"].get("runtime", {}).get("stopped"),
        "achieved_rate_hz": stats["achieved_rate_hz"],
        "deadline_miss_pct": stats["deadline_miss_pct"],
    }
    if dashboard:
        point["dashboard_cpu_fraction_of_one_core"] = round(cpus[0], 3) if len(cpus) == 1 else None
        point["states_logged"] = int(m.group(1)) if m else None
        point["states_decimated"] = int(m.group(2) or 0) if m else None
        point["lag_p50_ms"] = int(m.group(3)) if m and m.group(3) else None
        point["lag_max_ms"] = int(m.group(4)) if m and m.group(4) else None
    return point


def run(n: int = 12, duration: float = 30.0) -> dict[str, Any]:
    point = _launch(["-n", str(n), "--duration", str(duration)], dashboard=True)
    return {"benchmark": "dashboard", "machine": machine(), "robots": n, "rate_hz": 50, "duration_s": duration, **point}


def run_large(duration: float = 20.0) -> dict[str, Any]:
    args = [*LARGE, "--duration", str(duration)]
    points = [_launch(args, dashboard=False), _launch(args, dashboard=True)]
    without, with_ = points
    return {
        "benchmark": "dashboard-large",
        "machine": machine(),
        "command": "swarm launch " + " ".join(LARGE) + " --dashboard",
        "robots": 1000,
        "rate_hz": 20,
        "duration_s": duration,
        "points": points,
        "miss_pct_without_dashboard": without["deadline_miss_pct"],
        "miss_pct_with_dashboard": with_["deadline_miss_pct"],
        "lag_p50_ms": with_.get("lag_p50_ms"),
    }


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="swarm bench dashboard")
    p.add_argument("-n", type=int, default=12)
    p.add_argument("--duration", type=float, default=None, help="run length [s] (default 30, --large 20)")
    p.add_argument("--large", action="store_true", help="the README's 1000-robot lattice, without and with it")
    p.add_argument("--json")
    a = p.parse_args(argv)
    if a.large:
        write(run_large(a.duration or 20.0), a.json)
    else:
        write(run(a.n, a.duration or 30.0), a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
