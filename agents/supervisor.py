"""The supervisor process: `swarm supervisor [SCENARIO]` (or python -m agents.supervisor)."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence

from swarm.cli.flags import OUT_RULE, add_flags, add_zenoh_flags, default_out, prepare_out, zenoh_conf
from swarm.cli.process import run_node, stop_signals
from swarm.exceptions import ScenarioError
from swarm.runtime.bus.zenoh_bus import DEFAULT_SUPERVISOR_ENDPOINT, ZenohBus
from swarm.runtime.protocol.formation import runtime_refusal
from swarm.runtime.recording.outcome import exit_code
from swarm.settings import Settings

log = logging.getLogger("swarm.supervisor")


def build_parser(p: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = p or argparse.ArgumentParser(prog="swarm supervisor", description="Run a formation's virtual centre.")
    add_flags(p, "scenario", "mode", "dt", "duration", "graph", "formation", "allow", "join_timeout", "log_level")
    add_flags(p, "out", out=f"results directory (default {OUT_RULE})")
    add_zenoh_flags(p, f"endpoint to listen on (default {DEFAULT_SUPERVISOR_ENDPOINT})")
    return p


async def node(settings: Settings) -> int:
    from swarm.runtime.supervisor.supervisor import Supervisor, SupervisorOptions

    s = settings.run_scenario()
    period = settings.period_s(s)
    violations = settings.violations(s, period)  # refuses before opening a session
    if why := runtime_refusal(s):
        raise ScenarioError(why)
    out = settings.out or default_out(s.name, settings.mode)
    # A directory holding a run is not refused: this supervisor may adopt that run and continue it.
    prepare_out(out, force=True)
    with ZenohBus(zenoh_conf(settings, "supervisor")) as bus:
        options = SupervisorOptions(
            period_s=period, violations=violations, join_timeout_s=settings.join_timeout, allowed=settings.allow
        )
        sup = Supervisor(s, settings.mode, bus, out, options)
        with stop_signals(sup.interrupt):
            summary = await sup.run()
    log.info("supervisor: results in %s (%s)", out, summary["runtime"]["stopped"])
    return exit_code(summary)  # 0 completed, 1 degraded, 2 aborted, 130 interrupted


def main(argv: Sequence[str] | None = None, args: argparse.Namespace | None = None) -> int:
    from swarm.runtime.supervisor.supervisor import SupervisorError

    args = args or build_parser().parse_args(argv)
    return run_node("swarm supervisor", args, node, {SupervisorError: (2, "")})


if __name__ == "__main__":
    raise SystemExit(main())
