#!/usr/bin/env bash
# API conformance (issue 15): schemathesis against a real `cairn serve` on a fresh demo data
# folder. Every operation in /api/v1/openapi.json gets a bounded number of generated requests
# (deterministic generation, so a run is repeatable) and every response is checked against the
# document: no server error, a documented status code, content type, headers and body schema,
# schema-violating input refused, and schema-valid input accepted (except where validity
# depends on state the document cannot describe: tests/python/schemathesis.toml names each
# such operation and why). Run by `make test` (scripts/test.sh); needs target/debug/cairn.
#
# A valid API token of the demo admin is sent with every request, and security parameters
# (the session cookie, the bearer token) are not themselves fuzzed: a header value HTTP/1.1
# cannot parse is answered 400 with no body by the connection layer before any route
# (docs/api.md), which the document of the routes does not describe.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
source scripts/lib.sh

req=tests/python/schemathesis-requirements.txt
hash=$(sha256sum "$req" | cut -c1-12)
venv="${CAIRN_SCHEMATHESIS_VENV:-/var/cache/cairn/schemathesis-$hash}"
if [ ! -x "$venv/bin/st" ] || ! cmp -s "$req" "$venv/.cairn-requirements"; then
  say "schemathesis venv: creating $venv"
  python3 -c 'import venv, ensurepip' 2>/dev/null || ensure_apt python3-venv
  mkdir -p "$(dirname "$venv")"
  python3 -m venv "$venv"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$req"
  cp "$req" "$venv/.cairn-requirements"
fi

bin=target/debug/cairn
work=$(mktemp -d)
server=""
cleanup() { [ -n "$server" ] && kill "$server" 2>/dev/null; rm -rf "$work"; }
trap cleanup EXIT
RUST_LOG=warn "$bin" --data-dir "$work/data" demo --no-serve --episodes 2 --seconds 2 >/dev/null
token=$(RUST_LOG=warn "$bin" --data-dir "$work/data" token create admin 2>/dev/null)
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
RUST_LOG=warn "$bin" --data-dir "$work/data" serve --listen "127.0.0.1:$port" >"$work/serve.log" 2>&1 &
server=$!
# Ready when /readyz answers (python3, which the venv needs anyway; curl may be absent).
python3 - "$port" <<'PY'
import sys, time, urllib.request
for _ in range(100):
    try:
        urllib.request.urlopen(f"http://127.0.0.1:{sys.argv[1]}/readyz", timeout=1)
        sys.exit(0)
    except Exception:
        time.sleep(0.2)
sys.exit("the server did not become ready")
PY
say "API conformance (schemathesis, ${CAIRN_SCHEMATHESIS_EXAMPLES:-15} examples per operation)"
cd "$work"
"$venv/bin/st" --no-color --config-file "$root/tests/python/schemathesis.toml" \
  run "http://127.0.0.1:$port/api/v1/openapi.json" -H "Authorization: Bearer $token" \
  --generation-with-security-parameters=false \
  --max-examples "${CAIRN_SCHEMATHESIS_EXAMPLES:-15}" --generation-deterministic
