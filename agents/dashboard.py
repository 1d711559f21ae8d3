"""The dashboard process: `swarm dashboard` (or python -m agents.dashboard).

Sinks, several at once: --spawn (the native viewer; default when a display exists), --serve
(gRPC and the bundled web viewer, on 127.0.0.1 unless --bind says otherwise), --save FILE.
With no display and no sink chosen it saves to a file and says where. It announces
Event(kind="ready") on the events key once subscribed, and stops by itself after the supervisor's
Control(stop). SIGINT/SIGTERM close the recording properly, so a saved file is valid after either.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import signal
import sys
import threading
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import zenoh

from swarm.cli.errors import exit_on_error
from swarm.cli.flags import add_flags, add_zenoh_flags, settings_from, zenoh_conf
from swarm.cli.process import setup_logging, stop_signals
from swarm.io.dashboard import Dashboard, RerunSink
from swarm.runtime.bus.zenoh_bus import ZenohBus
from swarm.settings import Settings


def build_parser(p: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = p or argparse.ArgumentParser(prog="swarm dashboard", description="Live Rerun dashboard of a formation.")
    add_flags(p, "formation", "save", "serve", "spawn", "bind", "grpc_port", "web_port", "log_level")
    add_zenoh_flags(p, "endpoint to listen on (default tcp/127.0.0.1:0)")
    return p


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def make_sinks(settings: Settings) -> tuple[list[Any], list[str]]:
    """The Rerun sinks the settings ask for (a file when none is chosen and no display exists), and
    what to tell the user about them."""
    sinks: list[Any] = []
    notes: list[str] = []
    save, spawn = settings.save, settings.spawn
    if not (save or settings.serve or spawn):
        if has_display():
            spawn = True
        else:
            save = Path(f"runs/dashboard-{settings.formation}.rrd")
            notes.append(f"no display and no sink chosen: recording to {save} (open it with `rerun {save}`)")
    if save:
        save.parent.mkdir(parents=True, exist_ok=True)
        sinks.append(rr.FileSink(str(save)))
        notes.append(f"recording to {save}")
    if settings.serve:
        sinks.append(rr.GrpcServerSink(bind_ip=settings.bind, port=settings.grpc_port))
        grpc_url = f"rerun+http://{settings.bind}:{settings.grpc_port}/proxy"
        notes.append(f"web viewer: http://{settings.bind}:{settings.web_port}/?url={grpc_url}")
    if spawn:
        if not has_display():
            raise SystemExit(
                "swarm dashboard: --spawn needs a display (DISPLAY or WAYLAND_DISPLAY); use --save or --serve"
            )
        rr.spawn(port=settings.grpc_port + 1, connect=False)
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{settings.grpc_port + 1}/proxy"))
        notes.append("native viewer opened")
    return sinks, notes


async def record(formation: str, conf: zenoh.Config, sink: RerunSink, stopping: threading.Event) -> Dashboard:
    """Run the dashboard until the supervisor's Control(stop), SIGINT or SIGTERM."""
    stop = asyncio.Event()
    with stop_signals(stop.set):
        if stopping.is_set():  # a signal came while the recording and the session were being set up
            stop.set()
        with ZenohBus(conf) as bus:
            dash = Dashboard(bus, formation, sink)
            await dash.run(stop)
    return dash


def main(argv: Sequence[str] | None = None, args: argparse.Namespace | None = None) -> int:
    stopping = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):  # until the loop takes over: close the recording anyway
        signal.signal(sig, lambda *_: stopping.set())
    args = args or build_parser().parse_args(argv)
    try:
        settings = settings_from(args)
        conf = zenoh_conf(settings, "agent")
    except Exception as exc:
        return exit_on_error("swarm dashboard", exc)
    setup_logging(settings.log_level)
    formation = settings.formation
    rec = rr.RecordingStream("swarm", recording_id=str(uuid.uuid4()))
    sinks, notes = make_sinks(settings)
    rec.set_sinks(*sinks)
    if settings.serve:
        grpc_url = f"rerun+http://{settings.bind}:{settings.grpc_port}/proxy"
        rr.serve_web_viewer(web_port=settings.web_port, open_browser=False, connect_to=grpc_url)
    for note in notes:
        print(f"swarm dashboard: {note}", flush=True)
    sink = RerunSink(rec)
    try:
        dash = asyncio.run(record(formation, conf, sink, stopping))
    finally:
        sink.close()
    lag = ""
    if dash.lag_s:
        lag_ms = 1e3 * np.asarray(dash.lag_s)
        lag = f"; lag behind mission time p50 {np.median(lag_ms):.0f} ms, max {lag_ms.max():.0f} ms"
    skipped = dash.source.decimated
    drawn = f" ({skipped} more not drawn: decimated)" if skipped else ""
    print(f"swarm dashboard: closed after {dash.states} states{drawn}{lag}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
