#!/usr/bin/env bash
# The Python venv of the format checkers (tests/python/*.py: the real lerobot, h5py, ...).
# Source it, then call `ensure_pyenv`: it creates or reuses the venv at
#   ${CAIRN_PYENV:-/var/cache/cairn/pyenv-<first 12 hex of sha256(tests/python/requirements.txt)>}
# and exports CAIRN_TEST_PYTHON=<venv>/bin/python for the Rust tests that run the checkers.
# A venv counts as ready when its stamp equals the requirements file it was built from.
# Creating one downloads torch from PyPI (gigabytes); when a seed venv
# (${CAIRN_PYENV_SEED:-/var/cache/cairn/lerobot-0.4.4}) already holds every pin, it is copied
# instead, and pip then only checks the pins.

_pyenv_say() { printf '\033[1m==> %s\033[0m\n' "$*" >&2; }

# _pyenv_has_pins PYTHON REQUIREMENTS: true when every `name==version` line is installed.
_pyenv_has_pins() {
  local freeze; freeze=$("$1" -m pip freeze 2>/dev/null | tr 'A-Z_' 'a-z-') || return 1
  local pin
  while read -r pin; do
    pin=${pin%%#*}; pin=${pin// /}
    [ -z "$pin" ] && continue
    grep -qxF "$(printf '%s' "$pin" | tr 'A-Z_' 'a-z-')" <<<"$freeze" || return 1
  done <"$2"
}

ensure_pyenv() {
  local root; root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
  local req="$root/tests/python/requirements.txt"
  local hash; hash=$(sha256sum "$req" | cut -c1-12)
  local venv="${CAIRN_PYENV:-/var/cache/cairn/pyenv-$hash}"
  local stamp="$venv/.cairn-requirements"
  if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && cmp -s "$req" "$stamp"; then
    export CAIRN_TEST_PYTHON="$venv/bin/python"
    return 0
  fi
  local seed="${CAIRN_PYENV_SEED:-/var/cache/cairn/lerobot-0.4.4}"
  mkdir -p "$(dirname "$venv")"
  if [ ! -x "$venv/bin/python" ] && [ -x "$seed/bin/python" ] && _pyenv_has_pins "$seed/bin/python" "$req"; then
    _pyenv_say "Python venv: copying $seed to $venv (it has every pin)"
    cp -a "$seed" "$venv.tmp.$$" && mv "$venv.tmp.$$" "$venv"
  elif [ ! -x "$venv/bin/python" ]; then
    _pyenv_say "Python venv: creating $venv"
    local base="${CAIRN_PYTHON_BASE:-python3}"
    # Debian's python3 has venv (and ensurepip) in a package of its own.
    if ! "$base" -c 'import venv, ensurepip' 2>/dev/null && declare -F ensure_apt >/dev/null; then
      ensure_apt python3-venv
    fi
    # Created in place: an interrupted run leaves no stamp, so the next one completes it.
    "$base" -m venv "$venv"
  fi
  _pyenv_say "Python venv: installing tests/python/requirements.txt"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$req"
  "$venv/bin/python" -c 'import lerobot, h5py, pyarrow' \
    || { echo "the venv $venv cannot import lerobot/h5py/pyarrow" >&2; return 1; }
  cp "$req" "$stamp"
  export CAIRN_TEST_PYTHON="$venv/bin/python"
}
