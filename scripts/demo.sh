#!/usr/bin/env bash
# Starts the demo server (README: `make demo`): builds Cairn, creates the demo users and
# project in ./cairn-data (SQLite + local media folder), prints the passwords of new users,
# and serves http://127.0.0.1:8080. Extra arguments go to `cairn demo`.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/lib.sh
ensure_rust
ensure_build_deps
ensure_runtime_deps
cargo build --release --locked --bin cairn
exec ./target/release/cairn demo "$@"
