"""``scripts/bake_blend.py`` (the wrapper of the extension's ``ldp_bake`` command) under
plain Python with the bpy module (a subprocess)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import subprocess
import sys

import bpy
import numpy as np

from ldp_core.bvh import read_bvh
from ldp_core.kinematics import motion_positions
from ldp_core.scene import LIMITS, load_scene

from . import USER_DIR
from .helpers import REPO, load_script, world_joints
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


def test_bake_blend_onto_a_mixamo_rig_detects_its_map_and_refuses_an_unknown_rig(fresh, tmp_path):
    from . import rigs

    bones = rigs.preset_bones("mixamo")
    hero = rigs.build("Hero", rigs.mixamo(), rigs.body_joints(1.8))
    rigs.idle(hero, bones, ["mixamorig:RightHandIndex1"])
    plain = dataclasses.replace(rigs.mixamo(), extra=(), parent_matrix=None)
    rigs.build("Odd", plain, rigs.body_joints(1.6) + [3.0, 0.0, 0.0],
               [b.replace("mixamorig:", "bone_") for b in bones])  # fmt: skip
    source = tmp_path / "in.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(source))
    scene = {
        "version": 1, "fps": 30, "frames": 40,
        "people": [{"name": "hero", "armature": "Hero"}],
        "pushes": [{"person": "hero", "start_frame": 10, "duration_frames": 6,
                    "preset": "strong", "direction_deg": 90}],
    }  # fmt: skip
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    out = tmp_path / "hero.blend"
    done = _run("--scene", "scene.json", "--blend", source, "--out", out, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    bpy.ops.wm.open_mainfile(filepath=str(out))
    hero = bpy.data.objects["Hero"]
    assert hero.ldp.baked and hero.ldp.mass_kg == 0.0  # from its height
    tracks = [t.name for t in hero.animation_data.nla_tracks]
    assert tracks == ["LDP animation", "LDP reaction"]
    hips = world_joints_of(hero, "mixamorig:Hips", [1, 11, 40])
    assert np.linalg.norm(hips[2, :2] - hips[1, :2]) > 0.05, "the push moves the hero"

    # A rig whose names no preset knows: one line listing the missing joints and the fix.
    scene["people"] = [{"name": "odd", "mass_kg": 60, "armature": "Odd"}]
    scene["pushes"][0]["person"] = "odd"
    (tmp_path / "odd.json").write_text(json.dumps(scene))
    done = _run("--scene", "odd.json", "--blend", source, "--out", tmp_path / "o.blend",
                cwd=tmp_path)  # fmt: skip
    assert done.returncode == 2 and not (tmp_path / "o.blend").exists()
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith("bake_blend: error: armature 'Odd': no bone map fits this rig")
    assert "lacks 14 of the 14 joints every rig needs: hips, neck, r_clavicle" in line
    assert "and a spine bone (map at least one of spine_1, spine_2, spine_3" in line
    assert "'bone_map' in the scene file" in line
    # ... and with a bone map file it bakes.
    mapping = {k: b.replace("mixamorig:", "bone_") for k, b in zip(
        fresh.bone_maps.JOINT_KEYS, bones, strict=True)}  # fmt: skip
    (tmp_path / "odd_map.json").write_text(json.dumps(
        {"format": "ldp-bone-map", "version": 1, "name": "odd", "bones": mapping}))  # fmt: skip
    scene["people"][0]["bone_map"] = "odd_map.json"
    (tmp_path / "odd.json").write_text(json.dumps(scene))
    done = _run("--scene", "odd.json", "--blend", source, "--out", tmp_path / "o.blend",
                cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr


def test_bake_blend_blends_back_and_bakes_a_short_character(fresh, tmp_path):
    """``--blend-back N`` on a 1.2 m Mixamo rig with an idle (outside the model's statures):
    the report names both, the file has the blend-back track from the rest frame on."""
    from . import rigs

    bones = rigs.preset_bones("mixamo")
    kid = rigs.build("Kid", rigs.mixamo(), rigs.body_joints(1.2 / 1.08 / 0.92))
    rigs.idle(kid, bones, [], frames=(1, 120, 240))
    source = tmp_path / "in.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(source))
    scene = {
        "version": 1, "fps": 60, "frames": 300,
        "people": [{"name": "kid", "armature": "Kid", "mass_kg": 30}],
        "pushes": [{"person": "kid", "start_frame": 20, "duration_frames": 12,
                    "preset": "medium", "direction_deg": 0, "height_m": 0.85}],
    }  # fmt: skip
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    out = tmp_path / "kid.blend"
    done = _run("--scene", "scene.json", "--blend", source, "--out", out, "--blend-back", 10,
                cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "'Kid' back to its animation from frame" in done.stdout
    assert "'Kid' is outside the model's statures and was predicted 1.2" in done.stdout
    assert f"'Kid' weighs 30.0 kg, predicted at {LIMITS.min_mass_kg:g} kg" in done.stdout
    bpy.ops.wm.open_mainfile(filepath=str(out))
    kid = bpy.data.objects["Kid"]
    tracks = [t.name for t in kid.animation_data.nla_tracks]
    assert tracks == ["LDP animation", "LDP reaction", "LDP back to animation"]
    assert 21 < kid.ldp.back_frame < 290 and bpy.context.scene.ldp.blend_back_frames == 10


def world_joints_of(obj, bone: str, frames) -> np.ndarray:
    scene = bpy.context.scene
    out = []
    for frame in frames:
        scene.frame_set(frame)
        out.append(tuple(obj.matrix_world @ obj.pose.bones[bone].head))
    return np.array(out)


def test_bake_blend_runs_no_scripts_of_the_blend(fresh, tmp_path):
    """A .blend from elsewhere with a text block registered on load: with auto-run on in the
    preferences a plain open runs it (the control); bake_blend.py opens it with scripts off."""
    marker = tmp_path / "ran.txt"
    text = bpy.data.texts.new("evil.py")
    text.write(f"open({str(marker)!r}, 'w').write('ran')\n")
    text.use_module = True  # run when the file is opened with scripts on
    source = tmp_path / "in.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(source))
    (tmp_path / "scene.json").write_text(json.dumps({
        "version": 1, "frames": 10, "people": [{"name": "a", "mass_kg": 70, "pose": "default"}],
    }))  # fmt: skip
    paths = bpy.context.preferences.filepaths
    saved = paths.use_scripts_auto_execute
    paths.use_scripts_auto_execute = True
    try:
        bpy.ops.wm.open_mainfile(filepath=str(source))
        assert marker.read_text() == "ran", "the control: a plain open runs the file's script"
        marker.unlink()
        bake_blend = load_script("bake_blend")
        args = ["--scene", str(tmp_path / "scene.json"), "--blend", str(source), "--out",
                str(tmp_path / "o.blend")]  # fmt: skip
        assert bake_blend.main(args) == 0
    finally:
        paths.use_scripts_auto_execute = saved
    assert (tmp_path / "o.blend").is_file() and not marker.exists()


def test_farm_commands_give_the_blend_only_to_the_bake(tmp_path):
    """Blender must not open the user's .blend itself (with the worker's auto-run setting):
    it goes to the bake as ``--blend`` (after ``--command ldp_bake``, or after the script),
    which opens it with scripts off."""
    from ldp_core.farm.bake_tasks import BakeOptions, bake_argv, plan_bake_tasks

    scene = tmp_path / "s.json"
    scene.write_text("{}")
    blend = str(tmp_path / "in.blend")
    (task,) = plan_bake_tasks([scene], tmp_path / "out", blend).tasks
    for runner in ("blender", "blender-script", "python"):
        root = "" if runner == "blender" else str(REPO)
        argv = bake_argv(task, BakeOptions(root, runner=runner, blend=blend))
        if runner == "blender":
            bake = argv.index("--command") + 1
            assert argv[bake] == "ldp_bake" and str(REPO) not in " ".join(argv)
        else:
            bake = argv.index(str(REPO / "scripts" / "bake_blend.py"))
        assert blend not in argv[:bake] and argv[argv.index("--blend") + 1] == blend


def test_a_rerun_bakes_the_same_motion_into_other_bytes(fresh, tmp_path):
    """What a retried farm task gives: the same keys, bit for bit, in a file whose bytes
    differ (zstd-compressed, and Blender writes run-specific data), so compare motion."""
    from .helpers import _fcurves

    (tmp_path / "scene.json").write_text(json.dumps({
        "version": 1, "fps": 30, "frames": 20, "seed": 0,
        "people": [{"name": "p", "mass_kg": 75, "pose": "default"}],
        "pushes": [{"person": "p", "start_frame": 4, "duration_frames": 6, "preset": "strong",
                    "direction_deg": 0}],
    }))  # fmt: skip
    keys, raw = [], []
    for i in range(2):
        out = tmp_path / f"run{i}.blend"
        done = _run("--scene", "scene.json", "--out", out, cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        raw.append(out.read_bytes())
        bpy.ops.wm.open_mainfile(filepath=str(out), use_scripts=False)
        curves = _fcurves(bpy.data.actions["p.LDP"])
        keys.append({(c.data_path, c.array_index): [tuple(k.co) for k in c.keyframe_points]
                     for c in curves})  # fmt: skip
    assert keys[0] == keys[1] and len(keys[0]) > 20
    if bpy.app.version >= (5, 0, 0):  # 4.x writes uncompressed files by default
        assert raw[0][:4] == b"\x28\xb5\x2f\xfd", "zstd frame magic: 5.x compresses by default"
    assert raw[0] != raw[1]


def test_bake_blend_bone_map_names_a_preset(fresh, tmp_path):
    """``"bone_map": "mixamo"`` (a preset by name) on a rig of another namespace without toe
    bones bakes as detection does (head, hands and toes may be absent; it was refused); an
    unknown preset and a rig lacking a joint every rig needs are refused in one line."""
    from . import rigs

    bones = [b.replace("mixamorig:", "mixamorig7:") for b in rigs.preset_bones("mixamo")]
    plain = dataclasses.replace(rigs.mixamo(), extra=(), parent_matrix=None)
    hero = rigs.build("Hero", plain, rigs.body_joints(1.75), bones)
    bpy.context.view_layer.objects.active = hero
    bpy.ops.object.mode_set(mode="EDIT")
    for toe in (bones[17], bones[21]):
        hero.data.edit_bones.remove(hero.data.edit_bones[toe])
    bpy.ops.object.mode_set(mode="OBJECT")
    odd = list(bones)
    odd[12] = "mixamorig7:LeftElbow"  # instead of LeftForeArm
    rigs.build("Odd", plain, rigs.body_joints(1.6) + [3.0, 0.0, 0.0], odd)
    source = tmp_path / "in.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(source))

    def bake(armature, bone_map, out):
        scene = {
            "version": 1, "fps": 30, "frames": 30,
            "people": [{"name": "p", "mass_kg": 70, "armature": armature, "bone_map": bone_map}],
            "pushes": [{"person": "p", "start_frame": 5, "duration_frames": 6,
                        "preset": "strong", "direction_deg": 0}],
        }  # fmt: skip
        (tmp_path / "scene.json").write_text(json.dumps(scene))
        return _run("--scene", "scene.json", "--blend", source, "--out", out, cwd=tmp_path)

    out = tmp_path / "hero.blend"
    done = bake("Hero", "mixamo", out)
    assert done.returncode == 0, done.stderr
    bpy.ops.wm.open_mainfile(filepath=str(out), use_scripts=False)
    hero = bpy.data.objects["Hero"]
    stored = {e.name: e.bone for e in hero.ldp.bone_map}
    assert hero.ldp.baked and hero.ldp.bone_map_name == "Mixamo"
    assert stored["hips"] == "mixamorig7:Hips" and stored["r_toe"] == stored["l_toe"] == ""
    hips = world_joints_of(hero, "mixamorig7:Hips", [1, 30])
    assert np.linalg.norm(hips[1, :2] - hips[0, :2]) > 0.05, "the push moves the hero"

    done = bake("Hero", "maximo", tmp_path / "x.blend")
    assert done.returncode == 2 and not (tmp_path / "x.blend").exists()
    (line,) = done.stderr.strip().splitlines()
    assert line == ("bake_blend: error: scene: people[0].bone_map: unknown preset 'maximo'; "
                    "presets: ldp, mixamo, rigify, smpl, ue5, or a .json file")  # fmt: skip
    done = bake("Odd", "mixamo", tmp_path / "x.blend")
    assert done.returncode == 2 and not (tmp_path / "x.blend").exists()
    (line,) = done.stderr.strip().splitlines()
    assert line == ("bake_blend: error: scene: people[0].bone_map: armature 'Odd' lacks, in "
                    "map 'Mixamo', 1 of the 14 joints every rig needs: l_forearm; name their "
                    "bones in a bone map JSON file, or map them in the LDP panel (Bone "
                    "Map)")  # fmt: skip
