"""Bake the demo scene headless and render a few frames of the mannequins.

    python scripts/render_demo.py [--scene examples/demo_line5.json] [--out out]
    blender -b --python-exit-code 1 -P scripts/render_demo.py -- [--scene ...] [--out ...]

Bakes the scene with ``scripts/bake_blend.py`` (same code as the Bake button) into
``OUT/demo.blend``, adds a floor, a sun and a camera looking at the line from the side,
saves that again (so the .blend opens ready to render), then renders ``--frames`` scene
frames with Cycles on the CPU at low samples into ``OUT/demo_<frame>.png``. Exit status 2
with one line on stderr on failure.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import bpy
import mathutils

ROOT = Path(__file__).resolve().parents[1]


def _material(name: str, color) -> bpy.types.Material:
    mat = bpy.data.materials.new(name)
    if mat.node_tree is None:  # Blender < 5.0 makes materials without nodes
        mat.use_nodes = True
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*color, 1.0)
    return mat


def stage(characters) -> None:
    """Floor, sun, camera (side view of all characters' start positions), materials."""
    scene = bpy.context.scene
    if scene.world is None:
        scene.world = bpy.data.worlds.new("LDP sky")
    sky = (0.55, 0.62, 0.72)
    scene.world.color = sky
    background = scene.world.node_tree.nodes.get("Background") if scene.world.node_tree else None
    if background is not None:  # worlds use nodes in Blender 5
        background.inputs["Color"].default_value = (*sky, 1.0)
    hips = [obj.matrix_world.translation for obj in characters]
    center = sum(hips, mathutils.Vector()) / len(hips)
    span = max((h - center).length for h in hips) + 1.5
    bpy.ops.mesh.primitive_plane_add(size=40.0, location=(center.x, center.y, 0.0))
    bpy.context.active_object.data.materials.append(_material("LDP floor", (0.55, 0.55, 0.5)))
    bpy.ops.object.light_add(type="SUN", rotation=(0.7, 0.2, 0.6))
    bpy.context.active_object.data.energy = 3.0
    target = mathutils.Vector((center.x + 0.8, center.y, 0.9))
    eye = mathutils.Vector((target.x, target.y - 2.2 * span - 3.0, 1.6))
    bpy.ops.object.camera_add(location=eye)
    camera = bpy.context.active_object
    camera.rotation_euler = (target - eye).to_track_quat("-Z", "Y").to_euler()
    scene.camera = camera
    body = _material("LDP mannequin", (0.8, 0.42, 0.18))
    for obj in characters:
        for child in obj.children:
            if child.type == "MESH":
                child.data.materials.append(body)


def render(out_dir: Path, frames: list[int], samples: int) -> list[Path]:
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.render.resolution_x, scene.render.resolution_y = 960, 540
    scene.render.image_settings.file_format = "PNG"
    written = []
    for k in frames:
        frame = scene.frame_start + k
        scene.frame_set(frame)
        scene.render.filepath = str(out_dir / f"demo_{frame:04d}.png")
        bpy.ops.render.render(write_still=True)
        written.append(Path(scene.render.filepath))
        print(f"[render_demo] rendered {written[-1]}", flush=True)
    return written


def main(argv: list[str] | None = None) -> int:
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
    parser = argparse.ArgumentParser(description="Bake and render the LDP demo scene.")
    parser.add_argument(
        "--scene",
        default=str(ROOT / "examples" / "demo_line5.json"),
        help="scene file (default: %(default)s)",
    )
    parser.add_argument(
        "--out", default=str(ROOT / "out"),
        help="folder of demo.blend and demo_<frame>.png (default: %(default)s)",
    )  # fmt: skip
    parser.add_argument(
        "--frames", type=int, nargs="+", default=[0, 40, 80, 160],
        help="scene frames to render, 0 = the first (default: %(default)s)",
    )  # fmt: skip
    parser.add_argument(
        "--samples", type=int, default=16, help="Cycles samples per pixel (default: %(default)s)"
    )
    args = parser.parse_args(argv)
    from ldp_core.fileio import module_from_path

    addon = module_from_path("bake_blend", ROOT / "scripts" / "bake_blend.py").load_addon()
    command = addon.command  # the extension's headless bake (blender -b --command ldp_bake)
    out_dir = Path(args.out)
    blend = out_dir / "demo.blend"
    from ldp_core.errors import LDPError

    try:
        command.run(command.arguments(["--scene", args.scene, "--out", str(blend)]))
        stage(addon.bake.characters(bpy.context.scene))
        command.save_atomic(blend)
        render(out_dir, args.frames, args.samples)
    except (command.BakeBlendError, LDPError) as exc:
        print(f"render_demo: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
