"""Shared by the benchmarks: run `swarm launch`, time its run from the supervisor's lifecycle events
and sample its processes' CPU and memory (psutil); state each runtime figure's ratio to the raw
Zenoh baseline (measured in the same invocation: swarm/bench/raw.py) and write the result.

The run is timed on this process's monotonic clock: the benchmark listens on its own loopback
endpoint and subscribes to the formation's events key before launching; the supervisor connects
to it (SWARM_CONNECT; the agents keep their explicit --connect), so "run-started" and "stopped"
arrive here as they are published. "stopped" is published once the results are on disk.
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import psutil  # type: ignore[import-untyped]  # a dependency of rerun-sdk; no stubs installed

#: One process's samples: (monotonic s, cpu s, rss MiB).
Samples = list[tuple[float, float, float]]


def machine() -> dict[str, Any]:
    from importlib.metadata import version

    import numpy

    return {
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "numpy": numpy.__version__,
        "eclipse-zenoh": version("eclipse-zenoh"),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }


def formation_of(launch_args: Sequence[str]) -> str:
    """The formation `swarm launch ARGS` runs (its scenario, or the default demo's)."""
    from swarm.scenario import load_scenario

    name = launch_args[0] if launch_args and not launch_args[0].startswith("-") else "demo-switching"
    return load_scenario(name).formation


class LifecycleWatch:
    """The first arrival of each lifecycle event of one formation, on this process's monotonic clock."""

    def __init__(self, formation: str) -> None:
        from swarm.runtime.bus.zenoh_bus import ZenohBus, zenoh_config
        from swarm.runtime.launch.children import free_port
        from swarm.runtime.protocol.keys import Keys
        from swarm.runtime.protocol.messages import LIFECYCLE, Decoder, Event

        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.arrivals: dict[str, float] = {}
        self._lock = threading.Lock()
        self._dec, self._kinds = Decoder(Event), set(LIFECYCLE)
        self._bus = ZenohBus(zenoh_config(None, [], [self.endpoint]))
        self._bus.subscribe(Keys(formation).events, self._on_event)

    def _on_event(self, sample: Any) -> None:
        from swarm.runtime.protocol.messages import Dropped

        now = time.monotonic()  # stamped first: decoding is not part of the arrival
        try:
            kind = self._dec.decode(sample.payload).kind
        except Dropped:
            return
        if kind in self._kinds:
            with self._lock:
                self.arrivals.setdefault(kind, now)

    def env(self) -> dict[str, str]:
        """The environment that makes a launched supervisor connect to this watch."""
        return {**os.environ, "SWARM_CONNECT": self.endpoint}

    def seconds(self, first: str = "run-started", last: str = "stopped") -> float:
        """Monotonic seconds between two events' arrivals; NaN if either never came."""
        with self._lock:
            a, b = self.arrivals.get(first), self.arrivals.get(last)
        return b - a if a is not None and b is not None else float("nan")

    def close(self) -> None:
        self._bus.close()

    def __enter__(self) -> LifecycleWatch:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _matching(root: psutil.Process, kinds: tuple[str, ...]) -> list[psutil.Process]:
    """Descendants of root whose command line names one of kinds (e.g. "agents.robot")."""
    out = []
    for p in root.children(recursive=True):
        try:
            cmd = " ".join(p.cmdline())
        except psutil.Error:
            continue
        if any(k in cmd for k in kinds):
            out.append(p)
    return out


def cpu_fraction(samples: Samples, start: float = -float("inf"), end: float = float("inf")) -> float:
    """CPU seconds per wall second of one process between start and end (its samples within them)."""
    inside = [s for s in samples if start <= s[0] <= end]
    if len(inside) < 2 or inside[-1][0] - inside[0][0] <= 1.0:
        return float("nan")
    return (inside[-1][1] - inside[0][1]) / (inside[-1][0] - inside[0][0])


def _mean(xs: Sequence[float]) -> float:
    xs = [x for x in xs if x == x]
    return sum(xs) / len(xs) if xs else float("nan")


def launch_and_measure(
    args: list[str],
    out: Path,
    kinds: tuple[str, ...] = ("agents.robot", "agents.host"),
    timeout: float = 1800.0,
) -> dict[str, Any]:
    """Run `swarm launch ARGS --out OUT --quiet`; sample the matching processes every 0.5 s.

    run_s is the wall time from "run-started" to "stopped" (start-up and joining excluded);
    samples and event arrivals share this process's monotonic clock.
    """
    cmd = [sys.executable, "-m", "swarm.cli", "launch", *args, "--out", str(out), "--quiet"]
    samples: dict[int, Samples] = {}
    with LifecycleWatch(formation_of(args)) as watch:
        t0 = time.monotonic()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=watch.env())
        root = psutil.Process(proc.pid)
        # The output is read by a thread so that a chatty launch never blocks on a full pipe.
        output: list[str] = []
        reader = threading.Thread(target=lambda: output.append(proc.stdout.read() if proc.stdout else ""))
        reader.start()
        while proc.poll() is None:
            if time.monotonic() - t0 > timeout:
                proc.kill()
                break
            for p in _matching(root, kinds):
                try:
                    cpu = p.cpu_times()
                    rss = p.memory_info().rss / 2**20
                except psutil.Error:
                    continue
                samples.setdefault(p.pid, []).append((time.monotonic(), cpu.user + cpu.system, rss))
            time.sleep(0.5)
        proc.wait()
        reader.join()
        wall = time.monotonic() - t0
        arrivals = {k: round(v - t0, 3) for k, v in watch.arrivals.items()}
        run_s = watch.seconds()
        window = (watch.arrivals.get("run-started", -float("inf")), watch.arrivals.get("stopped", float("inf")))
    summary_path = out / "summary.json"
    return {
        "returncode": proc.returncode,
        "wall_s": wall,
        "run_s": run_s,
        "events_s": arrivals,
        "run_window": window,
        "processes": len(samples),
        "samples": samples,
        "cpu_fraction_per_process": _mean([cpu_fraction(s) for s in samples.values()]),
        "rss_mib_per_process": _mean([s[-1][2] for s in samples.values()]),
        "summary": json.loads(summary_path.read_text()) if summary_path.exists() else {},
        "output_tail": "".join(output)[-2000:],
    }


def loop_stats(summary: dict[str, Any]) -> dict[str, Any]:
    """The agents' own loop statistics from a run's summary: rate held, deadline misses, ages."""
    loops = summary.get("runtime", {}).get("loop", {})
    ticks = sum(v.get("ticks", 0) for v in loops.values()) or 1
    misses = sum(v.get("deadline_misses", 0) for v in loops.values())
    periods = [v["period_s"] for v in loops.values() if v.get("period_s")]
    ages = [v.get("nbr_age_p99_s", 0.0) for v in loops.values()]
    rx = [v.get("rx_rate_hz", 0.0) for v in loops.values()]
    return {
        "loops": len(loops),
        "achieved_rate_hz": round(len(periods) / sum(periods), 2) if periods else None,
        "deadline_miss_pct": round(100.0 * misses / ticks, 3),
        "nbr_age_p99_ms": round(1e3 * max(ages), 1) if ages else None,
        "msgs_received_per_agent_s": round(sum(rx) / len(rx), 1) if rx else None,
    }


def write(result: dict[str, Any], path: str | None) -> None:
    """Print the result as JSON (then its ratios to the baseline, if any, one per line); write it to path."""
    text = json.dumps(result, indent=2)
    print(text)
    if result.get("ratios"):
        print("\n" + ratio_lines(result["ratios"]), flush=True)
    if path:
        Path(path).write_text(text + "\n")


def ratio(
    figure: str, runtime: float | None, baseline: float | None, better: str, unit: str = "", note: str = ""
) -> dict[str, Any]:
    """runtime / baseline for one figure; better says which way the ratio is good ("lower": latency,
    time per tick; "higher": steps per second). None where either figure is missing. note: what the
    ratio leaves out (e.g. both deadline-miss rates beside a steps ratio)."""
    value = None
    if runtime is not None and baseline is not None and math.isfinite(runtime) and baseline > 0:
        value = round(runtime / baseline, 3)
    return {
        "figure": figure,
        "runtime": runtime,
        "baseline": baseline,
        "unit": unit,
        "ratio": value,
        "better": better,
    } | ({"note": note} if note else {})


def ratio_lines(ratios: Sequence[dict[str, Any]]) -> str:
    """Human lines: "figure: runtime U vs raw U = ratio× (lower is better; 1 = raw Zenoh)"."""

    def num(x: float | None) -> str:
        return "—" if x is None else f"{x:.4g}"

    out = ["vs the raw Zenoh baseline measured in this invocation (ratio = runtime / raw):"]
    for r in ratios:
        unit = f" {r['unit']}" if r.get("unit") else ""
        out.append(
            f"  {r['figure']}: {num(r['runtime'])}{unit} vs raw {num(r['baseline'])}{unit} = {num(r['ratio'])}x"
            f" ({r['better']} is better; 1 = raw)" + (f"; {r['note']}" if r.get("note") else "")
        )
    return "\n".join(out)


def sample_state(**fields: Any) -> Any:
    """A realistic AgentState (every field set) for payload sizes and timings; fields override."""
    from swarm.runtime.protocol.messages import AgentState

    base: dict[str, Any] = dict(
        agent=7, seq=123456, tick=4321, t=86.42, x=1.234, y=-2.345, theta=0.5, e_x=0.01, e_y=-0.02,
        theta_e=0.003, v=0.3, omega=-0.1, input_tick=4321, neighbours=[1, 2, 3, 4], candidates=[1, 2, 3, 4],
        loop_period_s=0.02, nbr_age_max_s=0.02, sent_at=86.4201, rx_latency_p50_s=0.0003, rx_latency_p99_s=0.002,
        rx_rate_hz=250.0, nbr_age_p99_s=0.02, mode="realtime",
    )  # fmt: skip
    return AgentState(**(base | fields))


def payload_size() -> int:
    """Bytes of one encoded AgentState: the payload of the raw baseline."""
    from swarm.runtime.protocol.messages import encode

    return len(encode(sample_state()))
