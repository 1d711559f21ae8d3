#!/usr/bin/env python3
"""Zenoh configs for the secured deployment: mutual TLS on every link, access control at the router.

Usage: python3 deploy/secure/make-configs.py --certs DIR [--agents 6] [--router tls/router:7447] [--out DIR]

Writes router.json5 (TLS listener on 7447, mTLS, ACL) and one client config per identity
(supervisor.json5, operator.json5, agent-<i>.json5). Access control, by certificate common name,
is a whitelist (default_permission "deny"): a message no rule allows is dropped by the router.
- supervisor: everything. It alone may serve (declare a queryable on, and reply on) the
  reference and its cmd/* keys, and put the reference, ticks, clock, control and metrics.
- operator (swarm perturb / retune / dashboard): read anything under swarm/ (subscribe, query,
  liveliness), put only events (the dashboard's "ready"); it serves nothing.
- agent i: read anything under swarm/ except that it may not query command keys (nor another
  agent's queryable); put only under swarm/*/agent/i/** and swarm/*/cell/*/*/agent/i/**, never on
  cmd keys; hold a liveliness token only on its own swarm/*/alive/i; declare a queryable and reply
  only on its own swarm/*/perturb/i.
- every identity may be sent anything (egress is allowed); the filter is on what each sends.

Why a whitelist: Zenoh's deny rules match a message only when the rule's key expression
includes the message's, and explicit deny beats explicit allow. A queryable declared on
`swarm/**`, or a reply on the wildcard key `**` (Zenoh accepts both), is included by no rule
naming `swarm/*/reference`, so under "allow" by default it would pass; and "deny replies on
swarm/**" would also deny an agent's own perturbation replies. Under "deny" by default an
allow rule must include the message's key, so wildcards an identity was not given are refused.
The explicit deny rules below document (and keep, if an allow rule is ever widened) what must
never pass.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

#: What only the supervisor puts (and, for the reference, serves as a queryable).
SUPERVISOR_KEYS = ["reference", "tick", "clock", "control", "metrics", "events"]
#: What only the supervisor serves or answers: queryables and replies on these are its alone.
SERVED_KEYS = ["swarm/*/reference", "swarm/*/tick", "swarm/*/clock", "swarm/*/control", "swarm/*/cmd/**"]
COMMAND_KEYS = ["swarm/*/cmd/**", "swarm/*/perturb/*"]
#: Zenoh 1.10's access-control message kinds.
MESSAGES = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
]
READ = ["declare_subscriber", "query", "declare_liveliness_subscriber", "liveliness_query"]


def tls(certs: Path, name: str, listen: bool) -> dict[str, object]:
    side = "listen" if listen else "connect"
    return {
        "root_ca_certificate": str(certs / "ca.pem"),
        f"{side}_private_key": str(certs / f"{name}.key"),
        f"{side}_certificate": str(certs / f"{name}.pem"),
        "enable_mtls": True,
    }


#: As deploy/zenoh/*.json5: 1 s lease, and a dead link neither stalls routing nor outlives the lease.
LINK = {
    "lease": 1000,
    "keep_alive": 4,
    "queue": {"congestion_control": {"drop": {"wait_before_drop": 100}, "block": {"wait_before_close": 1000000}}},
}


def rule(rid: str, permission: str, flows: list[str], messages: list[str], keys: list[str]) -> dict[str, object]:
    return {"id": rid, "permission": permission, "flows": flows, "messages": messages, "key_exprs": keys}


def own_keys(i: int) -> list[str]:
    """Agent i's keys, flat and range-partitioned (swarm/<f>/cell/<cx>/<cy>/agent/<i>/state)."""
    return [f"swarm/*/agent/{i}/**", f"swarm/*/cell/*/*/agent/{i}/**"]


def own_token(i: int) -> str:
    return f"swarm/*/alive/{i}"


def own_queryable(i: int) -> str:
    return f"swarm/*/perturb/{i}"


def access_control(agents: int) -> dict[str, object]:
    ids = [f"agent-{i}" for i in range(1, agents + 1)]
    supervisor_puts = [f"swarm/*/{k}" for k in SUPERVISOR_KEYS]
    serve = ["declare_queryable", "reply"]
    rules = [
        rule("trusted", "allow", ["ingress", "egress"], MESSAGES, ["**"]),
        rule("deliver", "allow", ["egress"], MESSAGES, ["**"]),
        rule("read", "allow", ["ingress"], READ, ["swarm/**"]),
        rule("put-events", "allow", ["ingress"], ["put"], ["swarm/*/events"]),
        rule("no-commands", "deny", ["ingress"], ["put", "delete", "query"], COMMAND_KEYS),
        rule("no-supervisor-keys", "deny", ["ingress"], ["put", "delete"], supervisor_puts),
        rule(
            "no-supervisor-puts",
            "deny",
            ["ingress"],
            ["put", "delete"],
            [k for k in supervisor_puts if k != "swarm/*/events"],
        ),
        rule("serve-not-the-supervisors", "deny", ["ingress"], serve, SERVED_KEYS),
        rule("serve-no-agents", "deny", ["ingress"], serve, ["swarm/*/perturb/*"]),
    ]
    policies: list[dict[str, object]] = [
        {"id": "supervisor", "rules": ["trusted"], "subjects": ["supervisor"]},
        {
            "id": "operator",
            "rules": [
                "deliver",
                "read",
                "put-events",
                "no-supervisor-puts",
                "serve-not-the-supervisors",
                "serve-no-agents",
            ],
            "subjects": ["operator"],
        },
        {
            "id": "agents",
            "rules": ["deliver", "read", "no-commands", "no-supervisor-keys", "serve-not-the-supervisors"],
            "subjects": ids,
        },
    ]
    for i in range(1, agents + 1):
        rules.append(rule(f"own-keys-{i}", "allow", ["ingress"], ["put", "delete"], own_keys(i)))
        rules.append(rule(f"own-token-{i}", "allow", ["ingress"], ["liveliness_token"], [own_token(i)]))
        rules.append(rule(f"own-queryable-{i}", "allow", ["ingress"], serve, [own_queryable(i)]))
        mine = [f"own-keys-{i}", f"own-token-{i}", f"own-queryable-{i}"]
        others = [key for j in range(1, agents + 1) if j != i for key in [*own_keys(j), own_token(j), own_queryable(j)]]
        if others:
            rules.append(
                rule(f"not-others-keys-{i}", "deny", ["ingress"], ["put", "delete", "liveliness_token", *serve], others)
            )
            mine.append(f"not-others-keys-{i}")
        policies.append({"id": f"agent-{i}", "rules": mine, "subjects": [f"agent-{i}"]})
    subjects = [{"id": name, "cert_common_names": [name]} for name in ["supervisor", "operator", *ids]]
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


def router(certs: Path, agents: int) -> dict[str, object]:
    return {
        "mode": "router",
        "listen": {"endpoints": ["tls/0.0.0.0:7447"]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tx": LINK, "tls": tls(certs, "router", listen=True)}},
        "access_control": access_control(agents),
    }


def client(certs: Path, name: str, endpoint: str) -> dict[str, object]:
    return {
        "mode": "client",
        "connect": {
            "endpoints": [endpoint],
            "timeout_ms": -1,
            "exit_on_failure": False,
            "retry": {"period_init_ms": 250, "period_max_ms": 2000, "period_increase_factor": 2},
        },
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tx": LINK, "tls": tls(certs, name, listen=False)}},
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--certs", required=True, type=Path)
    p.add_argument("--agents", type=int, default=6)
    p.add_argument("--router", default="tls/router:7447", help="the endpoint clients connect to")
    p.add_argument("--out", type=Path, default=Path("deploy/secure/config"))
    a = p.parse_args()
    certs = a.certs.resolve()
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "router.json5").write_text(json.dumps(router(certs, a.agents), indent=2) + "\n")
    for name in ["supervisor", "operator", *(f"agent-{i}" for i in range(1, a.agents + 1))]:
        (a.out / f"{name}.json5").write_text(json.dumps(client(certs, name, a.router), indent=2) + "\n")
    print(f"router.json5 and client configs for supervisor, operator, agent-1..agent-{a.agents} in {a.out}")


if __name__ == "__main__":
    main()
