"""Joining a formation: the supervisor's reference, and the refusal to run beside a twin."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable

from swarm.exceptions import SwarmError
from swarm.runtime.bus import Bus
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import Reference

log = logging.getLogger("swarm.agent")


class AgentRefused(SwarmError):
    """The agent will not start (duplicate id, unstable gains at its period, ...)."""


async def fetch_reference(
    bus: Bus,
    keys: Keys,
    ids: list[int],
    timeout_s: float,
    now: Callable[[], float],
    take: Callable[[bytes], Reference | None],
) -> Reference:
    """Ask the supervisor for the reference until one is taken (`take` decodes and checks a reply)."""
    deadline = now() + timeout_s
    said = False
    while True:
        for reply in await bus.request(keys.reference, timeout_s=1.0):
            # Only an answer on the key asked (a queryable on ** could answer anything).
            if reply.ok and reply.key == keys.reference and (ref := take(reply.payload)) is not None:
                return ref
        if now() > deadline:
            raise AgentRefused(f"no supervisor answered on {keys.reference} within {timeout_s:g} s")
        if not said:
            log.info("agents %s: waiting for the supervisor's reference on %s", ids, keys.reference)
            said = True
        await asyncio.sleep(0.2)


async def refuse_duplicates(bus: Bus, keys: Keys, ids: list[int], alive_per_supervisor: list[int]) -> None:
    """Refuse to run beside a live agent with one of our ids. The supervisor's view is
    authoritative (a fresh session may not reach every peer yet); a liveliness query backs it."""
    for i in ids:
        if i in alive_per_supervisor or await bus.alive(keys.alive(i), timeout_s=1.0):
            raise AgentRefused(
                f"agent {i} is already running in formation {keys.formation!r} (its liveliness "
                f"token {keys.alive(i)} exists): stop it first or start this one with another --id"
            )
