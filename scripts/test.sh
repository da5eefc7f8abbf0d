#!/usr/bin/env bash
# Set up .venv (extras train,test,plots,blender,ray) and run the whole test suite: ruff
# check, ruff format --check, pytest (tiers: tests/README.md).
# Usage: scripts/test.sh [pytest arguments]   e.g. scripts/test.sh tests/core -x
set -euo pipefail
if [ "${1:-}" = "-h" ] || [ "${1:-}" = "--help" ]; then  # the comment above, as help
  awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"
  exit 0
fi
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup_env.sh" train,test,plots,blender,ray
cd "$root"
.venv/bin/ruff check .
.venv/bin/ruff format --check .
.venv/bin/python -m pytest -q "$@"
