"""Joining a formation: the supervisor's reference and what it means to this node, and the
refusal to run beside a twin."""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from swarm.exceptions import SwarmError
from swarm.runtime.bus import Bus
from swarm.runtime.clock import LocalClock
from swarm.runtime.protocol.formation import FormationView, runtime_refusal
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import Reference
from swarm.runtime.protocol.trust import reference_problem
from swarm.scenario import parse_scenario_json

log = logging.getLogger("swarm.agent")


class AgentRefused(SwarmError):
    """The agent will not start (duplicate id, unstable gains at its period, ...)."""


async def fetch_reference(
    bus: Bus,
    keys: Keys,
    ids: list[int],
    timeout_s: float,
    clock: LocalClock,
    take: Callable[[bytes], Reference | None],
) -> Reference:
    """Ask the supervisor for the reference until one is taken (`take` decodes and checks a reply)."""
    deadline = clock.now() + timeout_s
    said = False
    while True:
        for reply in await bus.request(keys.reference, timeout_s=1.0):
            # Only an answer on the key asked (a queryable on ** could answer anything).
            if reply.ok and reply.key == keys.reference and (ref := take(reply.payload)) is not None:
                return ref
        if clock.now() > deadline:
            raise AgentRefused(f"no supervisor answered on {keys.reference} within {timeout_s:g} s")
        if not said:
            log.info("agents %s: waiting for the supervisor's reference on %s", ids, keys.reference)
            said = True
        await clock.sleep_until(clock.now() + 0.2)


async def refuse_duplicates(bus: Bus, keys: Keys, ids: list[int], alive_per_supervisor: list[int]) -> None:
    """Refuse to run beside a live agent with one of our ids. The supervisor's view is
    authoritative (a fresh session may not reach every peer yet); a liveliness query backs it."""
    for i in ids:
        if i in alive_per_supervisor or await bus.alive(keys.alive(i), timeout_s=1.0):
            raise AgentRefused(
                f"agent {i} is already running in formation {keys.formation!r} (its liveliness "
                f"token {keys.alive(i)} exists): stop it first or start this one with another --id"
            )


def view_of(msg: Reference, running: FormationView | None, ids: list[int], options: Any) -> FormationView | None:
    """What a reference means to this node, or None (logged) if it may not be adopted: unparsable,
    of another size, mode or absurd period (trust.py: reference_problem), or of another mode than
    the running one. Raises AgentRefused if this node cannot run in it at all (ids outside the
    formation, a formation the runtime does not run, unstable gains at its period)."""
    try:
        scenario = parse_scenario_json(msg.scenario_json, "reference")
    except SwarmError as exc:
        log.error("agents %s: rejected reference revision %d: %s", ids, msg.revision, exc)
        return None
    problem = reference_problem(msg, scenario, running.size if running else None, ids)
    if problem:
        log.error("agents %s: rejected %s", ids, problem)
        return None
    bad = [i for i in ids if not 1 <= i <= scenario.size]
    if bad:
        raise AgentRefused(f"agent ids {bad} are outside the formation's robots 1..{scenario.size}")
    period = msg.period_s if msg.period_s > 0 else scenario.dt_s
    if msg.mode == "realtime" and options.period_s:
        period = options.period_s
    if why := runtime_refusal(scenario):
        raise AgentRefused(why)
    view = FormationView(scenario, msg.revision, period, msg.mode)
    refusal = view.stability_refusal(ids, options.allow)
    if refusal:
        raise AgentRefused(refusal)
    if running is not None and view.mode != running.mode:
        log.error("agents %s: rejected reference %d: mode %s, running %s", ids, msg.revision, view.mode, running.mode)
        return None
    return view
