"""Benchmark of the Blender bake in background mode, on the add-on's rigs or retargeted ones.

    .venv/bin/python scripts/bench/bench_bake.py                     # the add-on's own rigs
    .venv/bin/python scripts/bench/bench_bake.py --rigs retargeted   # Mixamo, UE5, SMPL-X
    blender -b -P scripts/bench/bench_bake.py -- --rigs own          # inside Blender

Builds ``--people`` characters (at most 13) in a 4-3-3-3 block 0.7 m apart, the back one
pushed strong at frame 10, over ``--frames`` frames at 60 fps: with ``--rigs own`` the
add-on's rig (``rig.build_character``), with ``--rigs retargeted`` rigs of other conventions
(the rigs of the add-on tests, ``tests/blender/rigs.py``: Mixamo from FBX, UE5, SMPL-X in
turn, heights 1.60–1.85 m, each with an idle animation of its own). Then bakes ``--repeats``
times through ``bake.prepare`` / ``bake.apply`` (the code of the Bake button): reading (and
retargeting) the poses, ``ScenePredictor.predict``, and writing the keys (and NLA strips).
Prints the median of each part and of the whole, in seconds, and the machine. Needs the bpy
module (or Blender).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="ldp_bench_user_"))

import bpy  # noqa: E402

from ldp_core.provenance import machine_line  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ROWS = (4, 3, 3, 3)
SPOTS = [(-0.7 * r, 0.7 * (c - (n - 1) / 2)) for r, n in enumerate(ROWS) for c in range(n)]


def _load(name: str, path: Path):
    """The module at ``path`` (the add-on loader of a checkout, the test rigs)."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _empty_scene(frames: int):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 60, 1.0
    scene.frame_start, scene.frame_end = 1, frames
    return scene


def build_own(addon, people: int, frames: int) -> None:
    """``people`` characters of the add-on's own rig, the back one pushed."""
    from ldp_core.scene import default_pose, place_pose

    scene = _empty_scene(frames)
    body = default_pose()
    for i, (x, y) in enumerate(SPOTS[:people]):
        addon.rig.build_character(bpy.context, f"P{i:02d}", place_pose(body, 0.0, (x, y)), 75.0)
    _push_the_back_one(addon, scene, people)


def build_retargeted(addon, people: int, frames: int) -> None:
    """``people`` rigs of other conventions with idle animations, the back one pushed."""
    rigs = _load("ldp_test_rigs", ROOT / "tests" / "blender" / "rigs.py")
    scene = _empty_scene(frames)
    kinds = ("mixamo", "ue5", "smpl")
    for i, (x, y) in enumerate(SPOTS[:people]):
        kind = kinds[i % 3]
        convention = rigs.placed(rigs.CONVENTIONS[kind](), (x, y))
        height = 1.60 + 0.25 * i / max(people - 1, 1)
        obj = rigs.build(f"P{i:02d}", convention, rigs.body_joints(height))
        bones = rigs.preset_bones(kind)
        rigs.idle(obj, bones, [e[0] for e in convention.extra], frames=(1, 60, frames))
        obj.ldp.is_character, obj.ldp.mass_kg = True, 75.0
    _push_the_back_one(addon, scene, people)


def _push_the_back_one(addon, scene, people: int) -> None:
    back = bpy.data.objects[f"P{min(people, len(SPOTS)) - 1:02d}"]
    addon.pushes.add_push(scene.ldp, back, kind="PRESET", preset="strong", start_frame=10)


def time_bakes(addon, repeats: int) -> dict[str, list[float]]:
    """Seconds of each part of ``repeats`` bakes of the current scene."""
    scene = bpy.context.scene
    predictor = addon.runtime.predictor(bpy.context)
    parts: dict[str, list[float]] = {"read": [], "predict": [], "write": [], "whole": []}
    for _ in range(repeats):
        t0 = time.perf_counter()
        prepared = addon.bake.prepare(scene)
        t1 = time.perf_counter()
        prediction = predictor.predict(prepared.scene)
        t2 = time.perf_counter()
        addon.bake.apply(prepared, prediction)
        t3 = time.perf_counter()
        for part, seconds in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t3 - t0), strict=True):
            parts[part].append(seconds)
    return parts


def _fcurves(action) -> list:
    """The F-curves of an action (Blender 4.4+ layered actions and the older kind)."""
    if "layers" not in action.bl_rna.properties:
        return list(action.fcurves)
    return [c for layer in action.layers for strip in layer.strips
            for bag in strip.channelbags for c in bag.fcurves]  # fmt: skip


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description="Median time of a background LDP bake.")
    parser.add_argument(
        "--rigs",
        choices=("own", "retargeted"),
        default="own",
        help="the add-on's own rig, or Mixamo / UE5 / SMPL-X rigs retargeted "
        "(default: %(default)s)",
    )
    parser.add_argument(
        "--people",
        type=int,
        default=13,
        help="characters, rows of 4, 3, 3, 3; at most 13 (default: %(default)s)",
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
    return parser


def main(argv: list[str] | None = None) -> int:
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
    parser = _parser()
    args = parser.parse_args(argv)
    if not 1 <= args.people <= len(SPOTS) or args.frames < 2 or args.repeats < 1:
        parser.error(f"--people must be 1 … {len(SPOTS)}, --frames ≥ 2 and --repeats ≥ 1")
    addon = _load("bake_blend", ROOT / "scripts" / "bake_blend.py").load_addon()
    (build_own if args.rigs == "own" else build_retargeted)(addon, args.people, args.frames)
    parts = time_bakes(addon, args.repeats)
    median = {part: statistics.median(seconds) for part, seconds in parts.items()}
    baked = [o for o in addon.bake.characters(bpy.context.scene) if o.ldp.baked_action]
    keys = sum(len(c.keyframe_points) for o in baked for c in _fcurves(o.ldp.baked_action))
    print(f"machine: {machine_line()}, bpy {bpy.app.version_string}")
    print(f"scene: {args.people} characters ({args.rigs} rigs) x {args.frames} frames, "
          f"{len(baked)} baked, {keys} keys per bake, median of {args.repeats}")  # fmt: skip
    print(f"read (+ retarget):  {median['read']:.3f} s")
    print(f"predict:            {median['predict']:.3f} s")
    print(f"read + predict:     {median['read'] + median['predict']:.3f} s")
    print(f"write keys (+ NLA): {median['write']:.3f} s")
    print(f"whole bake:         {median['whole']:.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
