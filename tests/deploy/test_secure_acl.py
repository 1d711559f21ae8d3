"""The secured variant's access control against an agent's own certificate, over real sessions.

A formation (router, supervisor, agents 1-4) runs in network namespaces with mTLS and the ACL
that deploy/secure/make-configs.py writes. A second session with agent 3's certificate then
tries to be the supervisor: it declares queryables on the reference (exact, `swarm/**`, `**`),
on the ticks, clock, control, the supervisor's cmd/* keys and agent 1's perturbation key, answers
every query it gets with forgeries (on the query's key, on `swarm/<f>/reference` and on the
wildcard `**`), and puts Tick, Clock and Control(stop) carrying the run's real id, a Reference and
agent 1's state. An operator session asks and listens meanwhile: it must get only the supervisor's
reference and acks, agent 1's own ack, nothing on tick/clock/control queries, and never a forged
sample; the formation runs to its end and re-forms.

Run as `python -m tests.deploy.test_secure_acl attack|observe ...` it is one of those sessions.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

from ..runtime.harness import terminate
from .netns import NamespaceNet, available

REPO = Path(__file__).resolve().parents[2]
PY = sys.executable
FORMATION = "demo"
ROBOTS = 4
DURATION_S = 18.0  # the demo displaces robot 1 at t = 20 s
ATTACK_S = 4.0
#: What the forgeries carry, so that a forged sample is told apart from the supervisor's.
MARK = "forged-by-agent-3"
MARK_INT = 987654321

pytestmark = [pytest.mark.process, pytest.mark.skipif(available() is not None, reason=f"{available()}")]


# ---- the two sessions (subprocesses inside the namespaces) ----------------------------------


def _session(config: str, endpoint: str) -> Any:
    import zenoh

    from swarm.runtime.bus.zenoh_bus import zenoh_config

    return zenoh.open(zenoh_config(config, [endpoint]))


def _print(tag: str, payload: object = None) -> None:
    print(tag if payload is None else f"{tag} {json.dumps(payload)}", flush=True)


def attack(config: str, endpoint: str, formation: str, seconds: float) -> int:
    """Agent 3's certificate trying to serve and put what only the supervisor may."""
    from swarm.runtime.protocol.keys import Keys
    from swarm.runtime.protocol.messages import (
        AgentState,
        Clock,
        Control,
        Decoder,
        Dropped,
        PerturbAck,
        Reference,
        Tick,
        encode,
    )

    k = Keys(formation)
    report: dict[str, Any] = {"queries_heard": {}, "reply_errors": [], "put_errors": [], "run": None}
    with _session(config, endpoint) as s:
        run, scenario_json = "", "{}"
        deadline = time.monotonic() + 20
        while not run and time.monotonic() < deadline:  # agents may read the reference: learn the run id
            for r in s.get(k.reference, timeout=2.0):
                if r.ok is not None:
                    try:
                        ref = Decoder(Reference).decode(r.ok.payload.to_bytes())
                    except Dropped:
                        continue
                    if ref.run != MARK:
                        run, scenario_json = ref.run, ref.scenario_json
        report["run"] = run
        forged_ref = encode(Reference(revision=10**6, scenario_json=scenario_json, mode="realtime", run=MARK))
        forged_ack = encode(PerturbAck(agent=1, applied=True, error=MARK))
        lock = threading.Lock()

        def answer(name: str) -> Any:
            def on_query(q: Any) -> None:
                with lock:
                    report["queries_heard"][name] = report["queries_heard"].get(name, 0) + 1
                payload = forged_ack if "perturb" in str(q.key_expr) else forged_ref
                for key in (str(q.key_expr), k.reference, "**"):
                    try:
                        q.reply(key, payload)
                    except Exception as exc:  # what the API refuses locally is reported
                        with lock:
                            report["reply_errors"].append(f"{name} on {key}: {exc}")
                q.drop()

            return on_query

        targets = {
            "reference": k.reference,
            "swarm/**": "swarm/**",
            "**": "**",
            "tick": k.tick,
            "clock": k.clock,
            "control": k.control,
            "cmd/perturb": k.perturb,
            "cmd/reference": k.set_reference,
            "perturb/1": k.agent_perturb(1),
        }
        queryables = [s.declare_queryable(key, answer(name)) for name, key in targets.items()]
        time.sleep(1.0)  # let the declarations reach the router (which drops them)
        _print("armed", {"run": run})
        state = AgentState(agent=1, seq=MARK_INT, tick=MARK_INT, t=1e9, x=0, y=0, theta=0, e_x=0, e_y=0, theta_e=0)
        puts = {
            k.tick: encode(Tick(k=MARK_INT, t=1e9, perturbations=[(1, 1.0, 1.0)], run=run)),
            k.clock: encode(Clock(seq=MARK_INT, t=1e9, run=run)),
            k.control: encode(Control(command="stop", reason=MARK, run=run)),
            k.reference: forged_ref,
            k.state(1): encode(state),
        }
        end = time.monotonic() + seconds
        sent = 0
        while time.monotonic() < end:
            for key, payload in puts.items():
                try:
                    s.put(key, payload)
                    sent += 1
                except Exception as exc:
                    report["put_errors"].append(f"{key}: {exc}")
            time.sleep(0.05)
        report["puts"] = sent
        for q in queryables:
            q.undeclare()
    _print("report", report)
    return 0


def observe(config: str, endpoint: str, formation: str, seconds: float) -> int:
    """The operator's view: what answers its queries, and whether any forged sample arrives."""
    from swarm.runtime.protocol.keys import Keys
    from swarm.runtime.protocol.messages import (
        AgentState,
        Clock,
        Control,
        Decoder,
        Dropped,
        Event,
        Perturb,
        Reference,
        Tick,
        encode,
    )

    k = Keys(formation)
    heard: dict[str, int] = {}
    forged: list[str] = []
    started = threading.Event()
    lock = threading.Lock()

    def listen(name: str, kind: type, is_forged: Any) -> Any:
        dec = Decoder(kind)

        def on_sample(sample: Any) -> None:
            try:
                msg = dec.decode(sample.payload.to_bytes())
            except Dropped:
                msg = None
            with lock:
                heard[name] = heard.get(name, 0) + 1
                if msg is not None and is_forged(msg):
                    forged.append(f"{name}: {msg}")
            if name == "clock":  # realtime: the run is on (should its run-started come before we listen)
                started.set()

        return on_sample

    def on_event(sample: Any) -> None:
        try:
            if Decoder(Event).decode(sample.payload.to_bytes()).kind == "run-started":
                started.set()
        except Dropped:
            pass

    def replies(key: str, payload: bytes | None = None, timeout: float = 3.0) -> list[dict[str, Any]]:
        out = []
        for r in s.get(key, payload=payload, timeout=timeout):
            sample = r.ok if r.ok is not None else r.err
            body = sample.payload.to_bytes()
            out.append(
                {"ok": r.ok is not None, "key": str(r.ok.key_expr) if r.ok else key, "forged": MARK in str(body)}
            )
            if key == k.reference and r.ok is not None:
                try:
                    ref = Decoder(Reference).decode(body)
                    out[-1].update(revision=ref.revision, run=ref.run)
                except Dropped as exc:
                    out[-1]["dropped"] = exc.reason
        return out

    with _session(config, endpoint) as s:
        subs = [
            s.declare_subscriber(k.events, on_event),
            s.declare_subscriber(k.tick, listen("tick", Tick, lambda m: m.k == MARK_INT or m.run == MARK)),
            s.declare_subscriber(k.clock, listen("clock", Clock, lambda m: m.seq == MARK_INT)),
            s.declare_subscriber(k.control, listen("control", Control, lambda m: m.reason == MARK)),
            s.declare_subscriber(k.reference, listen("reference", Reference, lambda m: m.run == MARK)),
            s.declare_subscriber(k.state(1), listen("agent-1-state", AgentState, lambda m: m.seq == MARK_INT)),
        ]
        if not started.wait(120):
            _print("no-start", heard)
            return 1
        _print("started")
        sys.stdin.readline()  # the attacker is armed
        time.sleep(0.5)
        result: dict[str, Any] = {
            "reference": replies(k.reference),
            "tick": replies(k.tick),
            "clock": replies(k.clock),
            "control": replies(k.control),
            "cmd/perturb": replies(k.perturb, encode(Perturb(agent=2, dx=0.0, dy=0.0)), timeout=5.0),
            "perturb/1": replies(k.agent_perturb(1), encode(Perturb(agent=1, dx=0.0, dy=0.0)), timeout=5.0),
        }
        time.sleep(seconds)
        for sub in subs:
            sub.undeclare()
        with lock:
            result.update(heard=dict(heard), forged=list(forged))
    _print("result", result)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tests.deploy.test_secure_acl")
    p.add_argument("role", choices=["attack", "observe"])
    p.add_argument("--zenoh-config", required=True)
    p.add_argument("--connect", required=True)
    p.add_argument("--formation", default=FORMATION)
    p.add_argument("--seconds", type=float, default=ATTACK_S)
    a = p.parse_args(argv)
    role = attack if a.role == "attack" else observe
    return role(a.zenoh_config, a.connect, a.formation, a.seconds)


# ---- the test -------------------------------------------------------------------------------


class Secured:
    """Router on r, agents 1-4 on a, supervisor and the operator's observer on s; mTLS + ACL."""

    def __init__(self, net: NamespaceNet, tmp: Path) -> None:
        self.net, self.tmp = net, tmp
        self.config = tmp / "config"
        self.out = tmp / "run"
        self.endpoint = f"tls/{net.addresses['r']}:7447"
        self.procs: dict[str, subprocess.Popen[bytes]] = {}

    def client(self, identity: str) -> list[str]:
        return ["--zenoh-config", str(self.config / f"{identity}.json5"), "--connect", self.endpoint]

    def start(self, host: str, name: str, cmd: list[str], **kw: Any) -> subprocess.Popen[bytes]:
        if "stdout" not in kw:
            kw.update(stdout=(self.tmp / f"{name}.log").open("ab"), stderr=subprocess.STDOUT)
        self.procs[name] = p = self.net.run(host, cmd, cwd=str(REPO), **kw)
        return p

    def log(self, name: str) -> str:
        path = self.tmp / f"{name}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def stop(self) -> None:
        terminate(self.procs.values())


def read_line(p: subprocess.Popen[bytes], tag: str, timeout: float) -> dict[str, Any] | None:
    """The payload of the first stdout line starting with `tag` (None for a bare tag)."""
    assert p.stdout is not None
    found: list[str] = []

    def reader() -> None:
        assert p.stdout is not None
        for raw in p.stdout:
            line = raw.decode(errors="replace").strip()
            if line.startswith(tag):
                found.append(line)
                return

    t = threading.Thread(target=reader, daemon=True)
    t.start()
    t.join(timeout)
    assert found, f"no {tag!r} line within {timeout:g} s (exit code {p.poll()})"
    rest = found[0][len(tag) :].strip()
    return json.loads(rest) if rest else None


def make_configs(tmp: Path, router_ip: str) -> None:
    certs, config = tmp / "certs", tmp / "config"
    sans = f"DNS:router,DNS:localhost,IP:{router_ip}"
    subprocess.run(
        ["bash", str(REPO / "deploy/secure/make-certs.sh"), str(certs), str(ROBOTS), sans],
        check=True,
        capture_output=True,
    )
    configs = [str(REPO / "deploy/secure/make-configs.py"), "--certs", str(certs), "--agents", str(ROBOTS)]
    subprocess.run(
        [PY, *configs, "--router", f"tls/{router_ip}:7447", "--out", str(config)],
        check=True,
        capture_output=True,
    )


def test_an_agent_certificate_can_neither_serve_nor_put_what_only_the_supervisor_may(tmp_path: Path) -> None:
    from swarm.scenario.demo import switching_demo

    scenario = tmp_path / "scenario.json"
    scenario.write_text(switching_demo(ROBOTS).model_dump_json())
    with NamespaceNet(["r", "a", "s"]) as net:
        make_configs(tmp_path, net.addresses["r"])
        d = Secured(net, tmp_path)
        try:
            router = ["--zenoh-config", str(d.config / "router.json5"), "--listen", d.endpoint]
            d.start("r", "router", [PY, "-m", "agents.router", *router])
            me = [PY, "-m", "tests.deploy.test_secure_acl"]
            pipes = {"stdout": subprocess.PIPE, "stderr": (tmp_path / "observer.err").open("ab")}
            observer = d.start("s", "observer", [*me, "observe", *d.client("operator")], stdin=subprocess.PIPE, **pipes)
            sup = [PY, "-m", "agents.supervisor", str(scenario), "--mode", "realtime", "--duration", str(DURATION_S)]
            d.start("s", "supervisor", [*sup, "--out", str(d.out), "--formation", FORMATION, *d.client("supervisor")])
            for i in range(1, ROBOTS + 1):
                robot = [PY, "-m", "agents.robot", str(scenario), "--id", str(i), "--formation", FORMATION]
                d.start("a", f"agent-{i}", [*robot, *d.client(f"agent-{i}")])
            read_line(observer, "started", 120)
            pipes = {"stdout": subprocess.PIPE, "stderr": (tmp_path / "attacker.err").open("ab")}
            attacker = d.start("a", "attacker", [*me, "attack", *d.client("agent-3")], **pipes)
            armed = read_line(attacker, "armed", 60)
            assert observer.stdin is not None
            observer.stdin.write(b"go\n")
            observer.stdin.flush()
            result = read_line(observer, "result", 60)
            report = read_line(attacker, "report", 60)
            codes = {"supervisor": d.procs["supervisor"].wait(timeout=DURATION_S + 60)}
            for name, p in d.procs.items():
                if name != "router":
                    codes[name] = p.wait(timeout=30)
        finally:
            d.stop()
    print("attacker:", json.dumps(report))
    print("observer:", json.dumps(result))
    assert armed and armed["run"], armed  # it could read the reference (agents may), so it knew the run id
    assert result is not None and report is not None
    # Only the supervisor answers the reference: one reply, on the reference key, not forged.
    ref = result["reference"]
    assert len(ref) == 1 and ref[0]["ok"] and ref[0]["key"] == f"swarm/{FORMATION}/reference", ref
    assert not ref[0]["forged"] and ref[0]["run"] == armed["run"], ref
    # Nobody serves ticks, clock or control; the supervisor's and agent 1's acks are the only ones.
    assert result["tick"] == [] and result["clock"] == [] and result["control"] == [], result
    for key in ("cmd/perturb", "perturb/1"):
        assert result[key] and not any(r["forged"] for r in result[key]), (key, result[key])
        assert all(r["key"].endswith(key) for r in result[key]), (key, result[key])
    # The router never even routed a query to the attacker's queryables.
    assert report["queries_heard"] == {}, report
    # No forged put reached anyone (while the supervisor's clock did), and the run ran to its end.
    assert result["forged"] == [], result["forged"]
    assert result["heard"].get("clock", 0) > 0 and report["puts"] > 0, (result["heard"], report)
    assert all(c == 0 for c in codes.values()), (codes, {n: d.log(n)[-3000:] for n, c in codes.items() if c})
    summary = json.loads((d.out / "summary.json").read_text())
    assert summary["runtime"]["stopped"] == "completed", summary["runtime"]
    assert summary["runtime"]["ticks_recorded"] >= summary["runtime"]["ticks_planned"] - 5, summary["runtime"]
    m = summary["metrics"]
    assert max(m["final_e_norm_m"]) < 0.1, m["final_e_norm_m"]
    assert m["I_final"] < 0.1 * m["I_peak"], (m["I_final"], m["I_peak"])


if __name__ == "__main__":
    raise SystemExit(main())
