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

from agents.common import add_zenoh_options, pick, session_config, setup_logging, stop_signals
from swarm.io.dashboard import Dashboard, RerunSink
from swarm.runtime.bus.zenoh_bus import DEFAULT_SUPERVISOR_ENDPOINT, ZenohBus, zenoh_config


def build_parser(p: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = p or argparse.ArgumentParser(prog="swarm dashboard", description="Live Rerun dashboard of a formation.")
    p.add_argument("--formation", default=None, help="formation name (env SWARM_FORMATION; default: demo)")
    p.add_argument("--save", metavar="FILE.rrd", help="record to this file")
    p.add_argument("--serve", action="store_true", help="serve gRPC and the web viewer")
    p.add_argument("--spawn", action="store_true", help="open the native viewer (needs a display)")
    p.add_argument("--bind", default="127.0.0.1", help="address --serve listens on (default 127.0.0.1)")
    p.add_argument("--grpc-port", type=int, default=9876)
    p.add_argument("--web-port", type=int, default=9090)
    p.add_argument("--log-level")
    add_zenoh_options(p, "endpoint to listen on (default tcp/127.0.0.1:0)")
    return p


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def make_sinks(args: argparse.Namespace, formation: str) -> tuple[list[Any], list[str]]:
    sinks: list[Any] = []
    notes: list[str] = []
    save = args.save
    if not (save or args.serve or args.spawn):
        if has_display():
            args.spawn = True
        else:
            save = f"runs/dashboard-{formation}.rrd"
            notes.append(f"no display and no sink chosen: recording to {save} (open it with `rerun {save}`)")
    if save:
        Path(save).parent.mkdir(parents=True, exist_ok=True)
        sinks.append(rr.FileSink(save))
        notes.append(f"recording to {save}")
    if args.serve:
        sinks.append(rr.GrpcServerSink(bind_ip=args.bind, port=args.grpc_port))
        grpc_url = f"rerun+http://{args.bind}:{args.grpc_port}/proxy"
        notes.append(f"web viewer: http://{args.bind}:{args.web_port}/?url={grpc_url}")
    if args.spawn:
        if not has_display():
            raise SystemExit(
                "swarm dashboard: --spawn needs a display (DISPLAY or WAYLAND_DISPLAY); use --save or --serve"
            )
        rr.spawn(port=args.grpc_port + 1, connect=False)
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{args.grpc_port + 1}/proxy"))
        notes.append("native viewer opened")
    return sinks, notes


def bus_config(args: argparse.Namespace) -> zenoh.Config:
    """The dashboard's Zenoh config: connect to the supervisor, listen on an ephemeral loopback port."""
    conf = session_config(args, [DEFAULT_SUPERVISOR_ENDPOINT], ["tcp/127.0.0.1:0"])
    if isinstance(conf, zenoh.Config):
        return conf
    flag = vars(args).get  # flags not given may be absent from args
    connect = flag("connect") or _env_list("SWARM_CONNECT") or [DEFAULT_SUPERVISOR_ENDPOINT]
    listen = flag("listen") or _env_list("SWARM_LISTEN") or ["tcp/127.0.0.1:0"]
    mode = flag("zenoh_mode") or os.environ.get("SWARM_ZENOH_MODE") or None
    return zenoh_config(flag("zenoh_config") or os.environ.get("SWARM_ZENOH_CONFIG"), connect, listen, mode)


def _env_list(name: str) -> list[str]:
    return [e.strip() for e in os.environ.get(name, "").split(",") if e.strip()]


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
    setup_logging(args.log_level)
    formation = pick(args.formation, "SWARM_FORMATION", "demo")
    rec = rr.RecordingStream("swarm", recording_id=str(uuid.uuid4()))
    sinks, notes = make_sinks(args, formation)
    rec.set_sinks(*sinks)
    if args.serve:
        rr.serve_web_viewer(
            web_port=args.web_port, open_browser=False, connect_to=f"rerun+http://{args.bind}:{args.grpc_port}/proxy"
        )
    for note in notes:
        print(f"swarm dashboard: {note}", flush=True)
    sink = RerunSink(rec)
    try:
        dash = asyncio.run(record(formation, bus_config(args), sink, stopping))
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
