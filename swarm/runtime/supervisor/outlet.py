"""What the supervisor puts on the bus: the reference, ticks (lockstep), the mission clock
(realtime), events (also into the recording), metrics, Control(stop), and perturbation requests to
an agent. Every Tick, Clock and Control it sends is noted (intake.OwnMessages), so the inlet can
refuse the ones it did not send; once `closed` (the run is over) late callbacks put nothing.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable, Mapping
from typing import Any

import msgspec

from swarm.runtime.bus import Bus, Publisher
from swarm.runtime.protocol.intake import OwnMessages
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import Clock, Control, Decoder, Dropped, Event, Perturb, PerturbAck, Tick
from swarm.runtime.protocol.messages import encode as _encode
from swarm.runtime.supervisor.archive import Archive
from swarm.runtime.supervisor.state import RunState

_ACK = Decoder(PerturbAck)
#: How long an agent has to acknowledge a perturbation.
PERTURB_ACK_S = 5.0


def on_loop(loop: asyncio.AbstractEventLoop, fn: Callable[..., None]) -> Callable[..., None]:
    """A bus callback (any thread) that runs fn on the event loop; dropped once the loop has closed."""

    def callback(*args: Any) -> None:
        try:
            loop.call_soon_threadsafe(fn, *args)
        except RuntimeError:  # the loop has closed: the process is shutting down
            pass

    return callback


class Outlet:
    """The supervisor's publishers (declared into the run's ExitStack) and every put it makes."""

    def __init__(self, state: RunState, archive: Archive, bus: Bus) -> None:
        self.state = state
        self.archive = archive
        self.bus = bus
        self.keys = state.keys
        self.own = OwnMessages(state.keys, state.run_id)
        self.closed = False
        self._pub: dict[str, Publisher] = {}

    def declare(self, stack: contextlib.ExitStack) -> None:
        """The publishers and the supervisor's liveliness token, closed with the stack."""
        k = self.keys
        for key in (k.reference, k.events, k.metrics, k.tick, k.clock):
            self._pub[key] = pub = self.bus.publisher(key)
            stack.enter_context(pub)
        stack.enter_context(self.bus.token(k.supervisor_alive))

    def put(self, key: str, msg: msgspec.Struct) -> None:
        if self.closed:  # late callbacks after the run put nothing
            return
        payload = _encode(msg)
        if key in self.own.kinds:
            self.own.sent(key, payload)
        self._pub[key].put(payload)

    def event(self, kind: str, agents: list[int], t: float | None = None, **detail: Any) -> None:
        """An event at mission time t (default: now) into the recording, and out."""
        ev = {"t": self.state.mission_time() if t is None else t, "kind": kind, "agents": agents, **detail}
        self.archive.event(ev)
        self.put(self.keys.events, Event(t=ev["t"], kind=kind, agents=agents, detail=detail))

    def stream_failed(self, message: str, detail: dict[str, Any]) -> None:
        """The stream's disk failed (it stops; the run goes on): say so."""
        self.event("disk-error", [], what="stream", **detail)

    def edge_events(self, events: list[dict[str, Any]]) -> None:
        """The recorder's edge events (they follow from the states: published, not recorded)."""
        for ev in events:
            self.put(self.keys.events, Event(t=ev["t"], kind=ev["kind"], agents=ev["agents"]))

    def metrics(self, k: int, dropped: Mapping[str, int]) -> None:
        state = self.state
        self.put(self.keys.metrics, self.archive.recorder.metrics(k, state.alive, dropped, state.mode))

    def reference(self) -> None:
        self.put(self.keys.reference, self.state.reference_message())

    def tick(self, tick: Tick) -> None:
        self.put(self.keys.tick, tick)

    def clock(self, seq: int) -> None:
        state = self.state
        self.put(self.keys.clock, Clock(seq=seq, t=state.mission_time(), ref_revision=state.revision, run=state.run_id))

    def stop_agents(self, reason: str) -> None:
        """Control(stop) with how the run ended (put even once closed: it is the last word)."""
        control = _encode(Control(command="stop", reason=reason, run=self.state.run_id))
        self.own.sent(self.keys.control, control)
        self.bus.put(self.keys.control, control)

    def stopped(self, t: float, reason: str) -> None:
        """The "stopped" event, once the results are on disk: whoever waits for it may read them."""
        self.put(self.keys.events, Event(t=t, kind="stopped", detail={"reason": reason, "run": self.state.run_id}))

    async def perturb(self, msg: Perturb) -> PerturbAck:
        """Ask agent msg.agent to displace its robot; its acknowledgement."""
        key = self.keys.agent_perturb(msg.agent)
        return await _ask(self.bus, key, msg, PERTURB_ACK_S, f"agent {msg.agent} did not acknowledge")


async def request_perturbation(
    bus: Bus, formation: str, agent: int, dx: float, dy: float, timeout_s: float = 10.0
) -> PerturbAck:
    """Ask the supervisor to displace a robot now; returns the agent's acknowledgement."""
    msg, silence = Perturb(agent=agent, dx=dx, dy=dy), f"no supervisor of formation {formation!r} answered"
    return await _ask(bus, Keys(formation).perturb, msg, timeout_s, silence)


async def _ask(bus: Bus, key: str, msg: Perturb, timeout_s: float, silence: str) -> PerturbAck:
    """Request a perturbation at key: the first acknowledgement, or a refusal saying `silence`."""
    for reply in await bus.request(key, _encode(msg), timeout_s=timeout_s):
        if reply.ok:
            try:
                ack: PerturbAck = _ACK.decode(reply.payload)
                return ack
            except Dropped:
                break
    return PerturbAck(agent=msg.agent, applied=False, error=silence)


__all__ = ["Outlet", "on_loop", "request_perturbation"]
