"""``scripts/bake_blend.py`` under plain Python with the bpy module (a subprocess)."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys

import bpy
import numpy as np

from ldp_core.bvh import read_bvh
from ldp_core.kinematics import motion_positions
from ldp_core.scene import load_scene

from . import USER_DIR
from .helpers import REPO, world_joints
from .test_bake import _fzj_file


def _run(*args, cwd):
    env = dict(os.environ, BLENDER_USER_RESOURCES=USER_DIR)
    return subprocess.run(
        [sys.executable, str(REPO / "scripts" / "bake_blend.py"), *map(str, args)],
        capture_output=True, text=True, cwd=cwd, env=env, timeout=300,
    )  # fmt: skip


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_bake_blend_with_an_existing_armature(fresh, predictor, tmp_path):
    bvh = tmp_path / "walker.bvh"
    _fzj_file(bvh)
    assert bpy.ops.ldp.import_bvh(filepath=str(bvh)) == {"FINISHED"}
    source = tmp_path / "in.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(source))
    digest = _digest(source)
    scene = {
        "version": 1, "fps": 30, "frames": 45, "seed": 3,
        "people": [
            {"name": "walker", "mass_kg": 70, "armature": "walker"},
            {"name": "bystander", "mass_kg": 80, "pose": "default", "position_m": [0.0, 1.5]},
        ],
        "pushes": [{"person": "walker", "start_frame": 3, "duration_frames": 6,
                    "preset": "strong", "direction_deg": 0}],
    }  # fmt: skip
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    out = tmp_path / "out" / "baked.blend"
    done = _run("--scene", "scene.json", "--blend", source, "--out", out, "--frame-start", 11,
                "--blend-in", 2, cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "[bake_blend] predicting 100%" in done.stdout
    assert _digest(source) == digest
    assert sorted(p.name for p in out.parent.iterdir()) == ["baked.blend"]

    bpy.ops.wm.open_mainfile(filepath=str(out))
    blender_scene = bpy.context.scene
    assert (blender_scene.frame_start, blender_scene.frame_end) == (11, 55)
    assert blender_scene.render.fps == 30 and blender_scene.ldp.seed == 3
    walker, bystander = bpy.data.objects["walker"], bpy.data.objects["bystander"]
    assert walker.ldp.baked and bystander.ldp.baked and walker.ldp.mass_kg == 70
    assert [b.name for b in bystander.data.bones] == [f"joint_{j}" for j in range(22)]
    # The bake starts at the push, Blender frame 11 + 3 = 14, from the walker's animated pose
    # there (BVH frame 0 is Blender frame 1: the recording's frame 13); it blends in from the
    # recording over 2 frames (--blend-in 2), which plays before.
    oracle = load_scene({
        **scene,
        "frames": 42,
        "people": [
            {"name": "bystander", "mass_kg": 80, "pose": "default", "position_m": [0.0, 1.5]},
            {"name": "walker", "mass_kg": 70, "pose": {"bvh": str(bvh), "frame": 13}},
        ],
        "pushes": [{**scene["pushes"][0], "start_frame": 0}],
    })  # fmt: skip
    prediction = predictor.predict(oracle)
    got = world_joints(bystander, range(11, 56))
    expected = prediction.positions("bystander")
    assert np.abs(got[3:] - expected).max() < 1e-3 and np.abs(got[:3] - expected[0]).max() < 1e-3
    got = world_joints(walker, range(16, 56))
    assert np.abs(got - prediction.positions("walker")[2:]).max() < 1e-3
    recording = read_bvh(bvh)
    np.testing.assert_allclose(world_joints(walker, [11, 13]),
                               motion_positions(recording)[[10, 12]], atol=1e-5)  # fmt: skip


def test_bake_blend_fails_cleanly(fresh, tmp_path):
    scene = {"version": 1, "fps": 60, "frames": 30,
             "people": [{"name": "x", "mass_kg": 70, "armature": "NoSuchRig"}]}  # fmt: skip
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    out = tmp_path / "out.blend"
    done = _run("--scene", "scene.json", "--out", out, cwd=tmp_path)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert lines == ["bake_blend: error: scene: people[0].armature: no object 'NoSuchRig' "
                     "in the .blend"]  # fmt: skip
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["scene.json"]


def test_bake_blend_never_writes_over_its_input(fresh, tmp_path):
    source = tmp_path / "in.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(source))
    digest = _digest(source)
    (tmp_path / "scene.json").write_text(json.dumps({
        "version": 1, "frames": 10, "people": [{"name": "a", "mass_kg": 70, "pose": "default"}],
    }))  # fmt: skip
    done = _run("--scene", "scene.json", "--blend", source, "--out", source, cwd=tmp_path)
    assert done.returncode == 2 and "is the input file" in done.stderr
    assert _digest(source) == digest
