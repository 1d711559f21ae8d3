"""A new reference, law or gains put in force on a running realtime formation (`swarm retune`):
over the in-memory bus on one virtual clock, so the 25-s mission takes seconds of wall time."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarm.cli import main as swarm
from swarm.core.reference import desired_states
from swarm.results import read_trajectory_csv
from swarm.runtime.bus import MemoryBus, Reply
from swarm.runtime.clock import VirtualClock
from swarm.runtime.protocol.keys import Keys
from swarm.runtime.protocol.messages import Decoder, Event
from swarm.runtime.supervisor.supervisor import Supervisor
from swarm.scenario.demo import switching_demo

from .formation_in_memory import run_in_memory

RETUNE_AFTER_S = 10.0


def test_retune_changes_the_reference_of_a_running_formation(tmp_path: Path) -> None:
    """A new trajectory put in force mid-run: every agent adopts revision 2 and follows it; gains
    that break a condition are refused, and the run goes on with revision 2."""
    base = switching_demo(duration_s=25.0)
    moved = base.reference.model_dump()
    moved["trajectory"]["centre"] = [0.5, 0.0]
    retuned = base.replace(reference=moved, gains={"c_e": [2.0, 3.0], "c_sigma": [1.0, 2.0]})
    bad = base.replace(gains={"c_e": [-1.0, 2.0], "c_sigma": [1.0, 2.0]})
    keys = Keys(base.formation)
    replies: dict[str, list[Reply]] = {}

    async def retune(bus: MemoryBus, sup: Supervisor) -> None:
        started = asyncio.Event()
        decoder = Decoder(Event)
        bus.subscribe(keys.events, lambda s: started.set() if decoder.decode(s.payload).kind == "run-started" else None)
        await started.wait()
        await asyncio.sleep(RETUNE_AFTER_S)  # virtual seconds
        replies["good"] = await bus.request(keys.set_reference, retuned.model_dump_json().encode())
        replies["bad"] = await bus.request(keys.set_reference, bad.model_dump_json().encode())

    summary, nodes = run_in_memory(base, tmp_path, "realtime", attack=retune, clock=VirtualClock())
    assert summary["runtime"]["stopped"] == "completed", summary["runtime"]
    [good] = replies["good"]
    assert json.loads(good.payload) == {"ok": True, "revision": 2}
    [refused] = replies["bad"]
    assert not json.loads(refused.payload)["ok"] and "positive-gains" in json.loads(refused.payload)["error"]
    assert all(node.view is not None and node.view.revision == 2 for node in nodes)

    events = [json.loads(x) for x in (tmp_path / "events.jsonl").read_text().splitlines()]
    changed = [e for e in events if e["kind"] == "reference-changed"]
    assert len(changed) == 1 and changed[0]["revision"] == 2
    cols = read_trajectory_csv(tmp_path / "trajectory.csv")
    # After the change the desired points moved by 0.5 m in x; the robots close that gap again.
    err = np.hypot(cols["e_x"], cols["e_y"])
    t_change = changed[0]["t"]
    assert RETUNE_AFTER_S - 0.1 < t_change < RETUNE_AFTER_S + 0.5, t_change
    jump = err[(cols["t"] > t_change) & (cols["t"] < t_change + 1.0)].max()
    end = err[cols["t"] >= cols["t"].max() - 0.5].max()
    print(f"\nretune: max |e| {jump:.3f} m in the second after the change, {end:.3f} m in the last 0.5 s")
    assert jump > 0.3 and end < 0.4 * jump, (jump, end)
    late = cols["t"] > t_change + 0.2
    ref = retuned.reference
    d = desired_states(ref.trajectory, ref.shape, cols["t"][late], ref.heading)
    rows = np.arange(late.sum())
    x_d = cols["x"][late] + cols["e_x"][late]
    np.testing.assert_allclose(x_d, d.p[rows, cols["agent"][late] - 1, 0], atol=1e-9)


class AnsweringBus:
    """What `swarm retune` sees of the network: one supervisor's answer (or none) to its request."""

    def __init__(self, answer: bytes | None) -> None:
        self.answer = answer
        self.asked: list[tuple[str, dict[str, Any]]] = []

    def __call__(self, config: object) -> AnsweringBus:
        return self

    def __enter__(self) -> AnsweringBus:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    async def request(self, key: str, payload: bytes, timeout_s: float = 5.0) -> list[Reply]:
        self.asked.append((key, json.loads(payload)))
        return [] if self.answer is None else [Reply(key, self.answer)]


@pytest.mark.parametrize(
    ("answer", "code", "said"),
    [
        (b'{"ok": true, "revision": 2}', 0, "in force as revision 2"),
        (b'{"ok": false, "error": "positive-gains: c_e must be > 0"}', 1, "refused: positive-gains"),
        (None, 1, "no supervisor of formation 'demo' answered"),
    ],
)
def test_swarm_retune_says_what_the_supervisor_answered(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    answer: bytes | None,
    code: int,
    said: str,
) -> None:
    bus = AnsweringBus(answer)
    monkeypatch.setattr("swarm.runtime.bus.zenoh_bus.ZenohBus", bus)
    scenario = tmp_path / "moved.json"
    scenario.write_text(switching_demo().model_dump_json())
    assert swarm(["retune", str(scenario), "--formation", "demo"]) == code
    out = capsys.readouterr()
    assert said in (out.out + out.err), out
    [(key, sent)] = bus.asked
    assert key == Keys("demo").set_reference and sent["name"] == switching_demo().name
