#!/usr/bin/env bash
# Make a CA and X.509 v3 certificates for the secured deployment (mutual TLS).
# Usage: deploy/secure/make-certs.sh [OUT_DIR] [N_AGENTS] [ROUTER_SANS]
#   OUT_DIR      default deploy/secure/certs
#   N_AGENTS     default 6: certificates agent-1 .. agent-N (common names = ACL subjects)
#   ROUTER_SANS  default DNS:router,DNS:localhost,IP:127.0.0.1 (add the router host's address)
# Also makes "supervisor" and "operator" (swarm perturb / retune / dashboard). Keys are PKCS#8.
set -euo pipefail
OUT="${1:-deploy/secure/certs}"
N="${2:-6}"
ROUTER_SANS="${3:-DNS:router,DNS:localhost,IP:127.0.0.1}"
mkdir -p "$OUT"
cd "$OUT"
openssl req -x509 -newkey rsa:2048 -nodes -keyout ca.key -out ca.pem -days 825 -subj "/CN=swarm-ca" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null
issue() {  # name sans
  local name="$1" sans="$2"
  openssl req -newkey rsa:2048 -nodes -keyout "$name.key" -out "$name.csr" -subj "/CN=$name" 2>/dev/null
  printf 'basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature,keyEncipherment\nextendedKeyUsage=serverAuth,clientAuth\nsubjectAltName=%s\n' \
    "$sans" > "$name.ext"
  openssl x509 -req -in "$name.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -out "$name.pem" -days 825 \
    -extfile "$name.ext" 2>/dev/null
  rm -f "$name.csr" "$name.ext"
}
issue router "$ROUTER_SANS"
issue supervisor "DNS:supervisor"
issue operator "DNS:operator"
for i in $(seq 1 "$N"); do issue "agent-$i" "DNS:agent-$i"; done
echo "certificates for router, supervisor, operator and agent-1..agent-$N in $OUT"
