#!/usr/bin/env bash
# Shared helpers for the README's commands: install what is missing, start PostgreSQL.
# Sourced by scripts/demo.sh and scripts/test.sh; safe to run again and again.

say() { printf '\033[1m==> %s\033[0m\n' "$*" >&2; }

apt_updated=0
# ensure_apt PACKAGE... : installs the Debian packages that are not installed yet.
ensure_apt() {
  local missing=()
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  local sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  if [ $apt_updated -eq 0 ]; then
    say "apt-get update"
    $sudo apt-get update -qq
    apt_updated=1
  fi
  say "installing ${missing[*]}"
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
}

# ensure_build_deps: the C libraries the crate links (HDF5 for episode files).
ensure_build_deps() {
  ensure_apt libhdf5-dev pkg-config
}

# ensure_runtime_deps: what the server runs besides itself (ffmpeg encodes LeRobot export videos).
ensure_runtime_deps() {
  ensure_apt ffmpeg
}

ensure_rust() {
  if ! command -v cargo >/dev/null 2>&1; then
    echo "cargo not found: install the Rust toolchain (https://rustup.rs) and retry" >&2
    exit 1
  fi
}

# ensure_s3s_fs: a real S3-protocol server for the object-storage tests (tests/s3.rs), built
# once from crates.io into /var/cache/cairn and reused; exports CAIRN_S3S_FS. 0.14 is the newest
# s3s-fs whose rust-version the toolchain here (1.95) meets; --locked takes its own lock file.
S3S_FS_VERSION=0.14.0
ensure_s3s_fs() {
  local root=/var/cache/cairn/s3s-fs-$S3S_FS_VERSION
  if [ ! -x "$root/bin/s3s-fs" ]; then
    say "building s3s-fs $S3S_FS_VERSION (once; cached in $root)"
    mkdir -p /var/cache/cairn
    cargo install s3s-fs --version "$S3S_FS_VERSION" --features binary --locked --root "$root" --quiet
  fi
  export CAIRN_S3S_FS="$root/bin/s3s-fs"
}

# ensure_node: Node.js and npm for the browser tests and the JS linters.
ensure_node() {
  command -v node >/dev/null 2>&1 && command -v npm >/dev/null 2>&1 || ensure_apt nodejs npm
}

# ensure_npm_deps: node_modules from package-lock.json (npm ci), redone when the lock changes.
ensure_npm_deps() {
  ensure_node
  local stamp=node_modules/.cairn-lock-stamp
  if [ ! -f "$stamp" ] || ! cmp -s package-lock.json "$stamp"; then
    say "npm ci"
    npm ci --no-audit --no-fund --loglevel=error
    cp package-lock.json "$stamp"
  fi
}

# ensure_postgres: a PostgreSQL server on 127.0.0.1:5432 that trusts local TCP connections and
# has a database `test`. Uses the machine's cluster when there is one (starting it if it is
# down); installs and configures one only when PostgreSQL is absent. Returns non-zero when no
# server could be had.
ensure_postgres() {
  if ! command -v pg_isready >/dev/null 2>&1 && [ ! -d /etc/postgresql ]; then
    ensure_apt postgresql
    local v; v=$(ls /etc/postgresql | sort -V | tail -n1)
    # A freshly installed cluster of ours: let local TCP connections in without a password,
    # as the test machines' clusters do.
    sed -i '1i host all all 127.0.0.1/32 trust' "/etc/postgresql/$v/main/pg_hba.conf"
  fi
  if ! pg_isready -q -h 127.0.0.1 -p 5432 2>/dev/null; then
    say "starting PostgreSQL"
    for v in $(ls /etc/postgresql 2>/dev/null); do
      pg_ctlcluster --skip-systemctl-redirect "$v" main start 2>/dev/null || pg_ctlcluster "$v" main start || true
    done
    for _ in $(seq 1 30); do
      pg_isready -q -h 127.0.0.1 -p 5432 && break
      sleep 1
    done
  fi
  pg_isready -q -h 127.0.0.1 -p 5432 || return 1
  if ! psql -h 127.0.0.1 -U postgres -d test -Atc 'select 1' >/dev/null 2>&1; then
    psql -h 127.0.0.1 -U postgres -d postgres -Atc 'create database test' >/dev/null 2>&1 || true
  fi
  psql -h 127.0.0.1 -U postgres -d test -Atc 'select 1' >/dev/null 2>&1
}
