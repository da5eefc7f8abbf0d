#!/usr/bin/env bash
# Create or update the project's virtual environment in .venv (idempotent).
# Usage: scripts/setup_env.sh [extras]   e.g. scripts/setup_env.sh train,test
# extras: comma-separated, from pyproject.toml (default: train,test); PYTHON picks the
# interpreter (default: python3.11, else python3).
set -euo pipefail
if [ "${1:-}" = "-h" ] || [ "${1:-}" = "--help" ]; then  # the comment above, as help
  awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"
  exit 0
fi
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
extras="${1:-train,test}"
venv="$root/.venv"
python="${PYTHON:-python3.11}"
command -v "$python" >/dev/null 2>&1 || python=python3
if [ ! -x "$venv/bin/python" ]; then
  echo "[setup] creating $venv with $("$python" --version)"
  "$python" -m venv "$venv"
fi
stamp="$venv/.ldp-installed-$extras"
if [ ! -f "$stamp" ] || [ "$root/pyproject.toml" -nt "$stamp" ]; then
  echo "[setup] installing ldp-push[$extras] (editable) into $venv"
  "$venv/bin/python" -m pip install -q --upgrade pip
  # numpy is pinned below 2: Blender's bundled numpy and the bpy wheel need it.
  "$venv/bin/python" -m pip install -q -e "$root[$extras]" "numpy==1.26.4"
  # pip check, except for one known false alarm: the bpy wheels on PyPI carry the tag
  # cp39-cp39-manylinux_2_28 whatever Python they are built for, so pip calls bpy
  # "not supported on this platform" although it installs and imports fine.
  if ! report="$("$venv/bin/python" -m pip check 2>&1)"; then
    if printf '%s\n' "$report" | grep -v '^bpy [0-9.]* is not supported on this platform$' | grep -q .; then
      printf '%s\n' "$report" >&2
      exit 1
    fi
  fi
  touch "$stamp"
fi
