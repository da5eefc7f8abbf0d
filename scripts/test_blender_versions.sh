#!/usr/bin/env bash
# Run the add-on tests (tests/blender) on several Blender versions, each bpy in its own venv
# under build/bpy-<label> (created once, reused). ldp_core comes from this checkout through
# PYTHONPATH, so Python 3.13 works too (the project itself pins 3.11).
#   scripts/test_blender_versions.sh            # all: 4.2 LTS, 4.5 LTS, newest 5.x on 3.13
#   scripts/test_blender_versions.sh 4.5        # only the labels given
# Prints one summary line per version; exits non-zero if any version failed.
# Usage: scripts/test_blender_versions.sh [label ...]   (labels: 4.2 4.5 5.x-py3.13)
set -uo pipefail
if [ "${1:-}" = "-h" ] || [ "${1:-}" = "--help" ]; then  # the comment above, as help
  awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"
  exit 0
fi
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
ort="$(.venv/bin/python -c 'import importlib.metadata as m; print(m.version("onnxruntime"))' 2>/dev/null || echo 1.32.0)"

# label | Python | bpy requirement
matrix=(
  "4.2|3.11|bpy>=4.2,<4.3"
  "4.5|3.11|bpy>=4.5,<4.6"
  "5.x-py3.13|3.13|bpy>=5.1"
)

find_python() {
  local version="$1"
  if command -v "python$version" >/dev/null 2>&1 && "python$version" -V >/dev/null 2>&1; then
    command -v "python$version"
  elif command -v pyenv >/dev/null 2>&1 && prefix="$(pyenv prefix "$version" 2>/dev/null)"; then
    echo "$prefix/bin/python$version"
  else
    ls -d "$HOME"/.pyenv/versions/"$version"*/bin/python"$version" 2>/dev/null | tail -1
  fi
}

summary=()
status=0
for entry in "${matrix[@]}"; do
  IFS='|' read -r label pyver requirement <<<"$entry"
  if [ "$#" -gt 0 ] && [[ ! " $* " =~ " $label " ]]; then
    continue
  fi
  venv="build/bpy-$label"
  python="$(find_python "$pyver")"
  if [ -z "$python" ] || [ ! -x "$python" ]; then
    summary+=("$label: SKIPPED (no Python $pyver on this machine)")
    continue
  fi
  if [ ! -x "$venv/bin/python" ]; then
    echo "[versions] creating $venv with $("$python" -V)"
    "$python" -m venv "$venv"
  fi
  echo "[versions] $label: installing $requirement"
  if ! "$venv/bin/python" -m pip install -q "$requirement" "onnxruntime==$ort" pytest \
      "setuptools>=77" >"$venv/install.log" 2>&1; then
    summary+=("$label: INSTALL FAILED (see $venv/install.log)")
    status=1
    continue
  fi
  bpy_version="$("$venv/bin/python" -c 'import importlib.metadata as m; print(m.version("bpy"))')"
  echo "[versions] $label: bpy $bpy_version, running tests/blender"
  log="$venv/pytest.log"
  PYTHONPATH="$root" "$venv/bin/python" -m pytest tests/blender -q -p no:cacheprovider \
    >"$log" 2>&1
  rc=$?
  result="$(grep -E '(passed|failed|error)' "$log" | tail -1)"
  summary+=("$label: bpy $bpy_version, Python $pyver: ${result:-no result} (exit $rc, log $log)")
  [ "$rc" -eq 0 ] || status=1
done
printf '%s\n' "${summary[@]}"
exit "$status"
