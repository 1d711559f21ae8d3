#!/usr/bin/env bash
# Write a containers.conf that makes Podman work on this kind of machine (NOTES §4) and print its
# path; use it with CONTAINERS_CONF=$(deploy/podman.conf.sh). runc (crun fails on this kernel's
# cgroup setup) and ulimits no higher than the hard limit here.
set -euo pipefail
OUT="${1:-${TMPDIR:-/tmp}/swarm-containers.conf}"
N="$(ulimit -Hn)"
[ "$N" = "unlimited" ] && N=1048576
cat > "$OUT" <<CONF
[containers]
default_ulimits = ["nofile=$N:$N", "nproc=32768:32768"]

[engine]
runtime = "runc"
CONF
echo "$OUT"
