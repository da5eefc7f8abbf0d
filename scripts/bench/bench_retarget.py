"""Benchmark of a background bake onto retargeted rigs: ``python scripts/bench/bench_retarget.py``.

Builds 13 characters of other conventions (the rigs of the add-on tests,
``tests/blender/rigs.py``: Mixamo from FBX, UE5, SMPL-X in turn, heights 1.60–1.85 m, each
with an idle animation of its own) in a 4-3-3-3 block 0.7 m apart, the back one pushed
strong at frame 10, over 300 frames at 60 fps, then bakes ``--repeats`` times through
``bake.prepare`` / ``bake.apply`` (the code of the Bake button): reading and retargeting the
poses, ``ScenePredictor.predict``, and writing the keys and NLA strips. Prints the median of each
part and of the whole, in seconds, and the machine. Needs the bpy module.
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

ROOT = Path(__file__).resolve().parents[2]


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def build_scene(addon, rigs, people: int, frames: int) -> None:
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 60, 1.0
    scene.frame_start, scene.frame_end = 1, frames
    rows = [4, 3, 3, 3]
    spots = [(-0.7 * r, 0.7 * (c - (n - 1) / 2)) for r, n in enumerate(rows) for c in range(n)]
    kinds = ("mixamo", "ue5", "smpl")
    for i, (x, y) in enumerate(spots[:people]):
        kind = kinds[i % 3]
        convention = rigs.placed(rigs.CONVENTIONS[kind](), (x, y))
        height = 1.60 + 0.25 * i / max(people - 1, 1)
        obj = rigs.build(f"P{i:02d}", convention, rigs.body_joints(height))
        bones = rigs.preset_bones(kind)
        rigs.idle(obj, bones, [e[0] for e in convention.extra], frames=(1, 60, frames))
        obj.ldp.is_character, obj.ldp.mass_kg = True, 75.0
    back = bpy.data.objects[f"P{min(people, len(spots)) - 1:02d}"]
    addon.pushes.add_push(scene.ldp, back, kind="PRESET", preset="strong", start_frame=10)


def main(argv: list[str] | None = None) -> int:
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
    parser = argparse.ArgumentParser(description="Median time of a background bake onto "
                                     "retargeted rigs.")  # fmt: skip
    parser.add_argument("--people", type=int, default=13, help="characters (default 13)")
    parser.add_argument("--frames", type=int, default=300, help="frames (default 300)")
    parser.add_argument("--repeats", type=int, default=5, help="bakes timed (default 5)")
    args = parser.parse_args(argv)
    addon = _load("bake_blend", ROOT / "scripts" / "bake_blend.py").load_addon()
    rigs = _load("ldp_test_rigs", ROOT / "tests" / "blender" / "rigs.py")
    build_scene(addon, rigs, args.people, args.frames)
    scene = bpy.context.scene
    predictor = addon.runtime.predictor(bpy.context)
    read_s, predict_s, write_s, total_s = [], [], [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        prepared = addon.bake.prepare(scene)
        t1 = time.perf_counter()
        prediction = predictor.predict(prepared.scene)
        t2 = time.perf_counter()
        addon.bake.apply(prepared, prediction)
        t3 = time.perf_counter()
        read_s.append(t1 - t0)
        predict_s.append(t2 - t1)
        write_s.append(t3 - t2)
        total_s.append(t3 - t0)
    moved = [o.name for o in addon.bake.characters(scene) if o.ldp.baked and o.ldp.baked_action]
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, bpy {bpy.app.version_string}")  # fmt: skip
    print(f"scene: {args.people} retargeted characters (Mixamo, UE5, SMPL-X) x "
          f"{args.frames} frames, {len(moved)} baked, median of {args.repeats}")  # fmt: skip
    print(f"read + retarget poses: {statistics.median(read_s):.3f} s")
    print(f"predict:               {statistics.median(predict_s):.3f} s")
    print(f"write keys + NLA:      {statistics.median(write_s):.3f} s")
    print(f"whole bake:            {statistics.median(total_s):.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
