#!/usr/bin/env bash
# The project's main job: the built-in demo scene (5 people in a line, the back one pushed).
#  1. predicts it with the shipped models into out/demo/ (one BVH per person, forces.npz,
#     summary.json, forces.png, preview.png) — `ldp predict`;
#  2. bakes it headless into out/demo.blend through the Blender add-on's bake code and
#     renders a few frames of the mannequins (Cycles, CPU, low samples) into out/demo_*.png.
# Evaluation on the FZJ Push benchmark has its own command (README, "Command line").
# Usage: scripts/run.sh   (no arguments; -h or --help prints this text)
set -euo pipefail
if [ "${1:-}" = "-h" ] || [ "${1:-}" = "--help" ]; then  # the comment above, as help
  awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"
  exit 0
fi
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# The runtime needs numpy + onnxruntime; plots draws the pictures, blender is bpy (the
# Blender module) for the bake and the renders. torch (train) is not needed here.
"$root/scripts/setup_env.sh" test,plots,blender
cd "$root"
scene=examples/demo_line5.json
echo "[run] predicting $scene into out/demo/"
.venv/bin/ldp predict "$scene" --out out/demo --plot --overwrite
echo "[run] baking $scene into out/demo.blend and rendering"
# Blender's user folder for this run only (no user add-ons or preferences), removed at exit.
user_dir="$(mktemp -d)"
trap 'rm -rf "$user_dir"' EXIT
BLENDER_USER_RESOURCES="$user_dir" .venv/bin/python scripts/render_demo.py --scene "$scene" --out out
echo "[run] done:"
echo "  out/demo/          BVH per person, forces.npz, summary.json, preview.png, forces.png"
echo "  out/demo.blend     the baked shot: open it in Blender 4.2 or newer and press play"
echo "  out/demo_*.png     renders of the mannequins"
