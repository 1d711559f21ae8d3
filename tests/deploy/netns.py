"""Hosts as Linux network namespaces on one bridge: the project's own test network.

Every address is inside namespaces this module creates (10.77.<n>.0/24); nothing is routed
to the machine's real interfaces. Needs root and iproute2.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass, field


def available() -> str | None:
    """None if namespaces can be made here, else why not."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    if shutil.which("ip") is None:
        return "iproute2 (ip) is not installed"
    probe = f"swprobe{os.getpid()}"
    r = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if r.returncode != 0:
        return f"ip netns add failed: {r.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


def sh(*cmd: str) -> None:
    r = subprocess.run(list(cmd), capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: {r.stderr.strip()}")


@dataclass
class NamespaceNet:
    """A bridge namespace and one namespace per host; host k gets 10.77.<subnet>.<k + 1>."""

    hosts: list[str]
    subnet: int = 77
    tag: str = field(default_factory=lambda: f"{os.getpid() % 100000}")
    addresses: dict[str, str] = field(default_factory=dict)

    def ns(self, host: str) -> str:
        return f"sw{self.tag}{host}"

    def veth(self, host: str) -> str:
        return f"v{self.tag}{host}"[:15]

    def __enter__(self) -> NamespaceNet:
        br = self.ns("br")
        sh("ip", "netns", "add", br)
        sh("ip", "-n", br, "link", "add", "br0", "type", "bridge")
        sh("ip", "-n", br, "link", "set", "br0", "up")
        sh("ip", "-n", br, "link", "set", "lo", "up")
        for k, host in enumerate(self.hosts):
            ns, veth = self.ns(host), self.veth(host)
            sh("ip", "netns", "add", ns)
            sh("ip", "-n", ns, "link", "set", "lo", "up")
            sh("ip", "-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", veth, "netns", br)
            sh("ip", "-n", br, "link", "set", veth, "master", "br0")
            sh("ip", "-n", br, "link", "set", veth, "up")
            addr = f"10.{self.subnet}.0.{k + 1}"
            sh("ip", "-n", ns, "addr", "add", f"{addr}/24", "dev", "eth0")
            sh("ip", "-n", ns, "link", "set", "eth0", "up")
            self.addresses[host] = addr
        return self

    def __exit__(self, *exc: object) -> None:
        for host in [*self.hosts, "br"]:
            subprocess.run(["ip", "netns", "pids", self.ns(host)], capture_output=True)
            for pid in subprocess.run(
                ["ip", "netns", "pids", self.ns(host)], capture_output=True, text=True
            ).stdout.split():
                subprocess.run(["kill", "-9", pid], capture_output=True)
            subprocess.run(["ip", "netns", "del", self.ns(host)], capture_output=True)

    def run(self, host: str, cmd: list[str], **kw: object) -> subprocess.Popen[bytes]:
        return subprocess.Popen(["ip", "netns", "exec", self.ns(host), *cmd], **kw)  # type: ignore[call-overload]

    def link(self, host: str, up: bool) -> None:
        """Cut or restore a host's link (its veth end on the bridge)."""
        sh("ip", "-n", self.ns("br"), "link", "set", self.veth(host), "up" if up else "down")
