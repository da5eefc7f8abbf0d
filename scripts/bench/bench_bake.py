"""Benchmark of the Blender bake in background mode: ``python scripts/bench/bench_bake.py``.

Builds 13 characters (the add-on's rig, a 4-3-3-3 block 0.7 m apart, the back one pushed)
over 300 frames at 60 fps, then bakes ``--repeats`` times through ``bake.bake`` (the code
of the Bake button): prediction (``ScenePredictor.predict``) plus keyframe writing. Prints the
median of each part and of the whole, in seconds, and the machine. Needs the bpy module
(or run under ``blender -b -P scripts/bench/bench_bake.py --``).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="ldp_bench_user_"))

import bpy  # noqa: E402


def load_addon():
    """The add-on module, found as ``scripts/bake_blend.py`` finds it."""
    path = Path(__file__).resolve().parents[1] / "bake_blend.py"
    spec = importlib.util.spec_from_file_location("bake_blend", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.load_addon()


def build_scene(addon, people: int, frames: int) -> None:
    from ldp_core.scene import default_pose, place_pose

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 60, 1.0
    scene.frame_start, scene.frame_end = 1, frames
    rows = [4, 3, 3, 3]
    spots = [(-0.7 * r, 0.7 * (c - (n - 1) / 2)) for r, n in enumerate(rows) for c in range(n)]
    body = default_pose()
    for i, (x, y) in enumerate(spots[:people]):
        addon.rig.build_character(bpy.context, f"P{i:02d}", place_pose(body, 0.0, (x, y)), 75.0)
    back = bpy.data.objects[f"P{min(people, len(spots)) - 1:02d}"]
    addon.pushes.add_push(scene.ldp, back, kind="PRESET", preset="strong", start_frame=10)


def main(argv: list[str] | None = None) -> int:
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
    parser = argparse.ArgumentParser(description="Median time of a background LDP bake.")
    parser.add_argument(
        "--people",
        type=int,
        default=13,
        help="people in the baked scene, rows of 4, 3, 3, 3; at most 13 (default: %(default)s)",
    )
    parser.add_argument(
        "--frames", type=int, default=300, help="frames of the shot (default: %(default)s)"
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=5,
        help="timed bakes; the median is reported (default: %(default)s)",
    )
    args = parser.parse_args(argv)
    addon = load_addon()
    build_scene(addon, args.people, args.frames)
    scene = bpy.context.scene
    predictor = addon.runtime.predictor(bpy.context)
    prediction_s, keys_s, total_s = [], [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        prepared = addon.bake.prepare(scene)
        prediction = predictor.predict(prepared.scene)
        t1 = time.perf_counter()
        addon.bake.apply(prepared, prediction)
        t2 = time.perf_counter()
        prediction_s.append(t1 - t0)
        keys_s.append(t2 - t1)
        total_s.append(t2 - t0)
    keys = sum(
        len(c.keyframe_points)
        for o in addon.bake.characters(scene)
        for c in _fcurves(o.ldp.baked_action)
    )
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, bpy {bpy.app.version_string}")  # fmt: skip
    print(f"scene: {args.people} characters x {args.frames} frames, {keys} keys per bake, "
          f"median of {args.repeats}")  # fmt: skip
    print(f"read + predict: {statistics.median(prediction_s):.3f} s")
    print(f"write keys:     {statistics.median(keys_s):.3f} s")
    print(f"whole bake:     {statistics.median(total_s):.3f} s")
    return 0


def _fcurves(action):
    if "layers" not in action.bl_rna.properties:
        return list(action.fcurves)
    return [
        c for layer in action.layers for s in layer.strips for b in s.channelbags for c in b.fcurves
    ]  # noqa: E501


if __name__ == "__main__":
    sys.exit(main())
