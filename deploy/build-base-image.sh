#!/usr/bin/env bash
# Build the local base image the Dockerfile's FROM names, without any image registry:
# debootstrap a minimal Debian bookworm, add Python, import it into Podman.
# Usage: deploy/build-base-image.sh [TAG]   (default localhost/swarm-base:bookworm; no-op if it exists)
set -euo pipefail
TAG="${1:-localhost/swarm-base:bookworm}"
if podman image exists "$TAG"; then
  echo "base image $TAG exists"
  exit 0
fi
MIRROR="$(awk '/^URIs:/ {print $2; exit}' /etc/apt/sources.list.d/debian.sources 2>/dev/null || true)"
if [ -z "$MIRROR" ]; then
  MIRROR="$(awk '/^deb / {print $2; exit}' /etc/apt/sources.list)"
fi
ROOTFS="$(mktemp -d /var/tmp/swarm-rootfs.XXXXXX)"
trap 'rm -rf "$ROOTFS"' EXIT
echo "debootstrap bookworm from $MIRROR into $ROOTFS"
debootstrap --variant=minbase bookworm "$ROOTFS" "$MIRROR" > "$ROOTFS.log" 2>&1 || { tail -20 "$ROOTFS.log"; exit 1; }
chroot "$ROOTFS" env -u TMPDIR DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
  python3 python3-venv python3-pip ca-certificates > /dev/null
cp /etc/ssl/certs/ca-certificates.crt "$ROOTFS/etc/ssl/certs/ca-certificates.crt"
chroot "$ROOTFS" apt-get clean
tar -C "$ROOTFS" -c . | podman import - "$TAG" > /dev/null
echo "base image $TAG built"
