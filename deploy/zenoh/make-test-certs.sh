#!/usr/bin/env bash
# make-test-certs.sh DIR [NAME ...]: a test certificate authority, and everything a secured Zenoh
# network of this project needs (deploy/zenoh/README.md), in DIR:
#   ca.pem                      the test CA's certificate (every party trusts it)
#   router.pem, router-key.pem  the router's certificate: names localhost, 127.0.0.1 and each NAME
#                               (a host name or an IP address the clients connect to)
#   ROLE.pem, ROLE-key.pem      a client certificate per role, common name explore-ROLE, for
#                               ROLE in node, launcher, monitor, supervisor, worker
#   users.txt                   the router's user:password dictionary (random passwords)
#   router.json5                deploy/zenoh/router.json5 with its paths in DIR
#   ROLE.json5                  deploy/zenoh/client.json5 for ROLE, paths in DIR, its password
# Keys are ECDSA P-256 in PKCS#8 (what rustls with ring reads), valid for 30 days: a test CA,
# not an operator's PKI. DIR is created if missing; files already in it are never overwritten
# (the script stops, naming the first one), so running it twice cannot replace a key in use.
set -euo pipefail

if [[ $# -lt 1 || "$1" == -* ]]; then
  echo "usage: make-test-certs.sh DIR [NAME ...]  (NAME: an extra host name or IP the router is reached at)" >&2
  exit 2
fi
dir=$1
shift
here=$(cd "$(dirname "$0")" && pwd)
roles=(node launcher monitor supervisor worker)
command -v openssl >/dev/null || { echo "error: make-test-certs.sh needs openssl" >&2; exit 1; }

mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
for f in ca.pem ca-key.pem router.pem router-key.pem users.txt router.json5; do
  [[ -e "$dir/$f" ]] && { echo "error: $dir/$f exists; make-test-certs.sh writes into an empty directory" >&2; exit 1; }
done
for r in "${roles[@]}"; do
  for f in "$r.pem" "$r-key.pem" "$r.json5"; do
    [[ -e "$dir/$f" ]] && { echo "error: $dir/$f exists; make-test-certs.sh writes into an empty directory" >&2; exit 1; }
  done
done
umask 077
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

# The CA.
key "$dir/ca-key.pem"
openssl req -x509 -new -key "$dir/ca-key.pem" -sha256 -days 30 -subj "/CN=explore test CA" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
  -out "$dir/ca.pem" 2>/dev/null

# sign NAME CN SAN: NAME.pem and NAME-key.pem, signed by the CA.
sign() {
  local name=$1 cn=$2 san=$3
  key "$dir/$name-key.pem"
  openssl req -new -key "$dir/$name-key.pem" -subj "/CN=$cn" -out "$work/$name.csr" 2>/dev/null
  {
    echo "basicConstraints=critical,CA:FALSE"
    echo "keyUsage=critical,digitalSignature"
    echo "extendedKeyUsage=serverAuth,clientAuth"
    echo "subjectAltName=$san"
  } >"$work/$name.ext"
  openssl x509 -req -in "$work/$name.csr" -CA "$dir/ca.pem" -CAkey "$dir/ca-key.pem" \
    -CAcreateserial -CAserial "$work/ca.srl" -days 30 -sha256 -extfile "$work/$name.ext" \
    -out "$dir/$name.pem" 2>/dev/null
}

san="DNS:localhost,IP:127.0.0.1"
for n in "$@"; do
  if [[ "$n" =~ ^[0-9.]+$ || "$n" == *:* ]]; then san+=",IP:$n"; else san+=",DNS:$n"; fi
done
sign router explore-router "$san"

# The router's configuration, and its dictionary.
sed "s#/etc/explore/tls#$dir#g" "$here/router.json5" >"$dir/router.json5"
: >"$dir/users.txt"
for r in "${roles[@]}"; do
  sign "$r" "explore-$r" "DNS:explore-$r"
  password=$(openssl rand -hex 16)
  echo "$r:$password" >>"$dir/users.txt"
  sed -e "s#/etc/explore/tls#$dir#g" -e "s#@ROLE@#$r#g" -e "s#@PASSWORD@#$password#g" \
    "$here/client.json5" >"$dir/$r.json5"
done
echo "made a test CA, the router's and 5 clients' certificates and configurations in $dir"
