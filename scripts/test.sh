#!/usr/bin/env bash
# The whole test suite (README: `make test`). Installs what is missing, starts PostgreSQL,
# then runs: the Rust tests on SQLite and PostgreSQL, the JS linters, the API conformance run
# (schemathesis) and the browser tests in real Chromium. With CI=true a PostgreSQL test that would be skipped is a failure.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/lib.sh

ensure_rust
ensure_build_deps
ensure_apt chromium fonts-dejavu-core postgresql-client ffmpeg

if ensure_postgres; then
  export TEST_POSTGRES_URL="${TEST_POSTGRES_URL:-postgres://postgres@127.0.0.1:5432/test}"
  # Schemas left by interrupted earlier runs.
  psql "$TEST_POSTGRES_URL" -Atc "select 'drop schema ' || nspname || ' cascade;' from pg_namespace where nspname like 'cairn_test_%'" \
    | psql -q "$TEST_POSTGRES_URL" >/dev/null 2>&1 || true
else
  if [ "${CI:-}" = "true" ]; then
    echo "CI=true but PostgreSQL could not be started: the PostgreSQL tests must run" >&2
    exit 1
  fi
  say "PostgreSQL unavailable: its tests will be skipped (they are required in CI)"
  unset TEST_POSTGRES_URL
fi

source scripts/pyenv.sh
ensure_pyenv
ensure_s3s_fs

say "Rust tests (SQLite${TEST_POSTGRES_URL:+ and PostgreSQL})"
cargo test --workspace --locked

say "JavaScript lint and type check"
ensure_npm_deps
npx --no-install eslint static/js tests/e2e tests/unit
npx --no-install tsc -p jsconfig.json
npm run -s unit

cargo build --locked --bin cairn
bash scripts/schemathesis.sh

say "Browser tests (Chromium)"
npm run -s e2e
