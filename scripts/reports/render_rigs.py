"""Render the same push on four rigs of other conventions and proportions, side by side.

    python scripts/reports/render_rigs.py [--out docs/img] [--frames 20 40 70]

Builds the rigs of the add-on tests (``tests/blender/rigs.py``): a Mixamo rig as FBX
imports it (Y-up centimetres, object turned 90° about X and scaled 0.01), 1.85 m in a
T-pose; a UE5 mannequin (centimetres, root bone, five spine bones, twist bones), 1.70 m
with long legs in an A-pose; an SMPL-X body (Euler rotations), 1.55 m — each with an idle
animation of its own — and a rig Rigify generates from its human meta-rig (baked on its FK
controls, the mesh on its deform bones); each with a mannequin mesh skinned to its bones,
4 m apart along x, facing +x. Each gets the same strong push towards +x at frame 20 (the
bake's first frame), baked through the add-on's Bake operator (blend-in 4 frames). Renders
``--frames`` with Workbench, 1000×300, into ``OUT/rigs_<frame>.png``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="ldp_render_user_"))

import bpy  # noqa: E402
import mathutils  # noqa: E402
import numpy as np  # noqa: E402

from ldp_core.fileio import module_from_path  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
RIGS = (  # preset, label, height m, legs, arms, arm lift deg, spot x m
    ("mixamo", "Mixamo (FBX) 1.85 m", 1.85, 1.0, 1.0, 80.0, -6.0),
    ("ue5", "UE5 mannequin 1.70 m", 1.70, 1.08, 0.95, 35.0, -2.0),
    ("smpl", "SMPL-X 1.55 m", 1.55, 0.95, 1.05, 80.0, 2.0),
)
RIGIFY_X = 6.0
PUSH_FRAME = 20


def _skin(addon, obj, bones: list[str], scale: float, deform: list[str] | None = None) -> None:
    """A mannequin mesh on the rig's mapped bones (rest heads in its data axes), skinned to
    them or to ``deform`` (a bone per joint)."""
    heads = np.array([obj.data.bones[b].head_local for b in bones]) / scale
    verts, faces, groups = addon.rig.mannequin_geometry(heads)
    mesh = bpy.data.meshes.new(f"{obj.name}.body")
    mesh.from_pydata((verts * scale).tolist(), [], faces)
    body = bpy.data.objects.new(f"{obj.name}.body", mesh)
    bpy.context.collection.objects.link(body)
    body.parent = obj
    for j, indices in groups.items():
        group = body.vertex_groups.new(name=(deform or bones)[j])
        if indices:
            group.add(indices, 1.0, "REPLACE")
    body.modifiers.new("Armature", "ARMATURE").object = obj


def build(addon, rigs) -> None:
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 60, 1.0
    scene.frame_start, scene.frame_end = 1, 100
    scene.ldp.blend_in_frames = 4
    for preset, label, height, legs, arms, lift, x in RIGS:
        convention = rigs.placed(rigs.CONVENTIONS[preset](), (x, 0.0))
        obj = rigs.build(preset.upper(), convention, rigs.body_joints(height, legs, arms, lift))
        bones = rigs.preset_bones(preset)
        rigs.idle(obj, bones, [e[0] for e in convention.extra], frames=(1, 30, 100))
        _skin(addon, obj, bones, float(np.linalg.norm(convention.data[:, 0])))
        obj.ldp.is_character, obj.ldp.mass_kg = True, 0.0  # mass from the height
        addon.pushes.add_push(scene.ldp, obj, kind="PRESET", preset="strong",
                              direction_deg=0.0, start_frame=PUSH_FRAME)  # fmt: skip
        scene.ldp.pushes[-1].fps = 60.0
        bpy.ops.object.text_add(location=(x - 0.7, -0.6, 2.1), rotation=(math.pi / 2, 0, 0))
        bpy.context.active_object.data.body = label
        bpy.context.active_object.scale = (0.22, 0.22, 0.22)
    _rigify(addon, rigs, scene)
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    bpy.ops.mesh.primitive_plane_add(size=40.0, location=(1.0, 0.0, 0.0))
    eye = mathutils.Vector((1.0, -13.5, 1.6))
    bpy.ops.object.camera_add(location=eye)
    camera = bpy.context.active_object
    camera.rotation_euler = (
        (mathutils.Vector((1.0, 0.0, 0.9)) - eye).to_track_quat("-Z", "Y").to_euler()
    )
    camera.data.lens = 29
    scene.camera = camera


def _rigify(addon, rigs, scene) -> None:
    """The rig Rigify generates from its human meta-rig at ``RIGIFY_X``, facing +x, skinned
    to its deform bones, pushed like the others."""
    import addon_utils

    if addon_utils.enable("rigify", default_set=True) is None:
        raise RuntimeError("render_rigs: Rigify (bundled with Blender) could not be enabled")
    scene.cursor.location = (RIGIFY_X, 0.0, 0.0)
    bpy.ops.object.armature_human_metarig_add()
    meta = bpy.context.active_object
    bpy.ops.pose.rigify_generate()
    if bpy.context.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    rig = bpy.data.objects["rig"]
    bpy.data.objects.remove(meta)
    rig.location, rig.rotation_euler = (RIGIFY_X, 0.0, 0.0), (0.0, 0.0, math.pi / 2)
    bones = rigs.preset_bones("rigify")
    _skin(addon, rig, bones, 1.0, [b.replace("ORG-", "DEF-") for b in bones])
    rig.ldp.is_character, rig.ldp.mass_kg = True, 0.0
    addon.pushes.add_push(scene.ldp, rig, kind="PRESET", preset="strong",
                          direction_deg=0.0, start_frame=PUSH_FRAME)  # fmt: skip
    scene.ldp.pushes[-1].fps = 60.0
    bpy.ops.object.text_add(location=(RIGIFY_X - 0.7, -0.6, 2.1), rotation=(math.pi / 2, 0, 0))
    bpy.context.active_object.data.body = "Rigify (FK controls)"
    bpy.context.active_object.scale = (0.22, 0.22, 0.22)


def render(out_dir: Path, frames: list[int]) -> list[Path]:
    scene = bpy.context.scene
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.resolution_x, scene.render.resolution_y = 1000, 300
    scene.display.shading.light = "STUDIO"
    scene.display.shading.show_cavity = False
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for frame in frames:
        scene.frame_set(frame)
        scene.render.filepath = str(out_dir / f"rigs_{frame:03d}.png")
        bpy.ops.render.render(write_still=True)
        written.append(Path(scene.render.filepath))
    return written


def main(argv: list[str] | None = None) -> int:
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--out",
        default=str(ROOT / "docs" / "img"),
        help="folder of the PNGs (default: %(default)s)",
    )
    parser.add_argument("--frames", type=int, nargs="+", default=[20, 40, 70],
                        help="frames to render (default 20 40 70)")  # fmt: skip
    args = parser.parse_args(argv)
    addon = module_from_path("bake_blend", ROOT / "scripts" / "bake_blend.py").load_addon()
    rigs = module_from_path("ldp_test_rigs", ROOT / "tests" / "blender" / "rigs.py")
    build(addon, rigs)
    for path in render(Path(args.out), args.frames):
        print(f"[render_rigs] wrote {path}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
