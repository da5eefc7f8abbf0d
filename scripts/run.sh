#!/usr/bin/env bash
# The project's main job: set up .venv, then evaluate on the FZJ Push eval split, both
# scenarios, writing out/<predictor>_<scenario>.json (metrics in m, FSE in cm).
# With models/ldp.json present it evaluates that model, otherwise the frozen-pose baseline.
# Data: $LDP_DATA, else ../shared/data/fzj_push next to the repository.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
data="${LDP_DATA:-$root/../shared/data/fzj_push}"
case "$data" in /*) ;; *) data="$PWD/$data" ;; esac
# The runtime needs only the base dependencies (numpy, onnxruntime); "test" adds pytest and
# ruff so the same venv also runs the core tests. torch (train) is not needed here.
"$root/scripts/setup_env.sh" test
cd "$root"
if [ -f models/ldp.json ]; then
  predictor=(--model models/)
  name=ldp
else
  predictor=(--baseline frozen)
  name=frozen
fi
for scenario in single group; do
  .venv/bin/ldp evaluate --data "$data" --scenario "$scenario" "${predictor[@]}" --by-label \
    --out "out/${name}_${scenario}.json"
done
