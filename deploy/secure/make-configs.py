#!/usr/bin/env python3
"""Zenoh configs for the secured deployment: mutual TLS on every link, access control at the router.

Usage: python3 deploy/secure/make-configs.py --certs DIR [--agents 6] [--router tls/router:7447] [--out DIR]

Writes router.json5 (TLS listener on 7447, mTLS, ACL) and one client config per identity
(supervisor.json5, operator.json5, agent-<i>.json5). Access control, by certificate common name:
- agents may not put, delete or query on command keys (swarm/*/cmd/**, swarm/*/agent/*/cmd/**),
  nor put on the supervisor's keys (reference, tick, clock, control, metrics, events);
- agent i may put (and hold a liveliness token) only under swarm/*/agent/i/** (and its
  partitioned state keys swarm/*/cell/*/*/agent/i/**);
- the supervisor and the operator keep the default: allow.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

SUPERVISOR_KEYS = ["reference", "tick", "clock", "control", "metrics", "events"]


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


def router(certs: Path, agents: int) -> dict[str, object]:
    ids = [f"agent-{i}" for i in range(1, agents + 1)]
    rules: list[dict[str, object]] = [
        {
            "id": "no-commands",
            "permission": "deny",
            "flows": ["ingress"],
            "messages": ["put", "delete", "query"],
            "key_exprs": ["swarm/*/cmd/**", "swarm/*/agent/*/cmd/**"],
        },
        {
            "id": "no-supervisor-keys",
            "permission": "deny",
            "flows": ["ingress"],
            "messages": ["put", "delete"],
            "key_exprs": [f"swarm/*/{k}" for k in SUPERVISOR_KEYS],
        },
    ]
    policies: list[dict[str, object]] = [{"rules": ["no-commands", "no-supervisor-keys"], "subjects": ids}]
    for i in range(1, agents + 1):
        # Flat and range-partitioned (swarm/<f>/cell/<cx>/<cy>/agent/<j>/state) agent keys.
        others = [
            key
            for j in range(1, agents + 1)
            if j != i
            for key in (f"swarm/*/agent/{j}/**", f"swarm/*/cell/*/*/agent/{j}/**")
        ]
        if others:
            rules.append(
                {
                    "id": f"only-own-keys-{i}",
                    "permission": "deny",
                    "flows": ["ingress"],
                    "messages": ["put", "delete", "liveliness_token"],
                    "key_exprs": others,
                }
            )
            policies.append({"rules": [f"only-own-keys-{i}"], "subjects": [f"agent-{i}"]})
    return {
        "mode": "router",
        "listen": {"endpoints": ["tls/0.0.0.0:7447"]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tx": LINK, "tls": tls(certs, "router", listen=True)}},
        "access_control": {
            "enabled": True,
            "default_permission": "allow",
            "rules": rules,
            "subjects": [{"id": name, "cert_common_names": [name]} for name in ids],
            "policies": policies,
        },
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
