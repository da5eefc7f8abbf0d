"""Bakes through the operators match ``ScenePredictor`` on the same scene, written independently
here as a scene dict; the file around the bake is kept, restored and saved."""

from __future__ import annotations

import bpy
import numpy as np
import pytest

from ldp_core.bvh import Motion, read_bvh, write_bvh
from ldp_core.kinematics import motion_positions
from ldp_core.rotations import euler_zyx_deg_to_matrix
from ldp_core.scene import default_pose, load_scene

from .helpers import data_checksum, data_rows, world_joints

TOL_M = 1e-3


def _add(name, at, mass=75.0, height=0.0, heading=0.0):
    bpy.context.scene.cursor.location = (at[0], at[1], 0.0)
    assert bpy.ops.ldp.add_character(
        name=name, mass_kg=mass, height_m=height, heading_deg=heading
    ) == {"FINISHED"}
    return bpy.context.view_layer.objects.active


def _push(obj, **values):
    with bpy.context.temp_override(active_object=obj, object=obj):
        assert bpy.ops.ldp.add_push(**values) == {"FINISHED"}


def _assert_matches(prediction, objs, frame_start=1, held_from=None):
    """Baked joints from ``frame_start`` on match the prediction; from ``held_from`` (an
    earlier frame) to there the character holds the prediction's first pose."""
    for obj in objs:
        expected = prediction.positions(obj.name)
        frames = range(frame_start, frame_start + expected.shape[0])
        got = world_joints(obj, frames)
        err = np.abs(got - expected).max()
        assert err < TOL_M, f"{obj.name}: baked joints differ by {err:.2e} m"
        if held_from is not None:
            before = world_joints(obj, range(held_from, frame_start))
            err = np.abs(before - expected[:1]).max()
            assert err < TOL_M, f"{obj.name}: joints before the bake's start differ by {err:.2e}"


def test_bake_two_characters_matches_predictor(fresh, predictor):
    a = _add("A", (0.0, 0.0), mass=70.0, height=1.75)
    b = _add("B", (1.2, 0.5), mass=85.0)
    _push(a, kind="PRESET", preset="strong", direction_deg=0.0, start_frame=10, height_m=1.3)
    _push(b, kind="VECTOR", force_N=(0.0, 300.0, 0.0), start_frame=40, duration_frames=10)
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    # The bake starts at the first push (Blender frame 10 = scene frame 0).
    oracle = load_scene({
        "version": 1, "fps": 60, "frames": 111,
        "people": [
            {"name": "A", "mass_kg": 70, "pose": {"default": True, "height_m": 1.75},
             "position_m": [0, 0]},
            {"name": "B", "mass_kg": 85, "pose": "default", "position_m": [1.2, 0.5]},
        ],
        "pushes": [
            {"person": "A", "start_frame": 0, "duration_frames": 12, "preset": "strong",
             "direction_deg": 0, "height_m": 1.3},
            {"person": "B", "start_frame": 30, "duration_frames": 10, "force_N": [0, 300, 0],
             "height_m": 1.3},
        ],
    })  # fmt: skip
    prediction = predictor.predict(oracle)
    travel = np.linalg.norm(prediction.positions("A")[-1, 0, :2])
    assert travel > 0.05, "the pushed character should move"
    _assert_matches(prediction, [a, b], frame_start=10, held_from=1)
    # The net force is keyed as custom properties, sampled at the scene frames.
    net = prediction.net_force("A")
    for frame in (1, 15, 60):
        bpy.context.scene.frame_set(frame)
        np.testing.assert_allclose(
            [a[k] for k, _ in fresh.adapter.FORCE_PROPS], net[max(frame - 10, 0)], rtol=1e-5,
            atol=1e-3,
        )  # fmt: skip


def test_24fps_scene_and_character_facing_minus_y(fresh, predictor):
    scene = bpy.context.scene
    scene.render.fps, scene.frame_start, scene.frame_end = 24, 5, 76
    c = _add("C", (0.5, -0.5), heading=-90.0)
    _push(c, kind="VECTOR", force_N=(0.0, -350.0, 0.0), start_frame=9, duration_frames=5)
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    oracle = load_scene({
        "version": 1, "fps": 24, "frames": 68,
        "people": [{"name": "C", "mass_kg": 75, "pose": "default", "position_m": [0.5, -0.5],
                    "heading_deg": -90}],
        "pushes": [{"person": "C", "start_frame": 0, "duration_frames": 5,
                    "force_N": [0, -350, 0], "height_m": 1.3}],
    })  # fmt: skip
    prediction = predictor.predict(oracle)
    assert prediction.positions("C")[-1, 0, 1] < -0.55, "pushed along -y, facing -y"
    _assert_matches(prediction, [c], frame_start=9, held_from=5)


def _fzj_file(path, frames=30) -> None:
    """An FZJ-hierarchy BVH: the default body with the arms swinging."""
    body = default_pose()
    angles = np.zeros((frames, 22, 3))
    swing = 15.0 * np.sin(np.linspace(0, np.pi, frames))
    angles[:, 7, 1], angles[:, 11, 1] = swing, -swing
    local = euler_zyx_deg_to_matrix(angles) @ body.rotations
    root = body.root_positions + np.linspace(0, 0.05, frames)[:, None] * [1, 0, 0]
    write_bvh(path, Motion(body.offsets, root, local))


def test_fzj_bvh_import_bake_clear_and_rebake(fresh, predictor, tmp_path):
    bvh = tmp_path / "walker.bvh"
    _fzj_file(bvh)
    assert bpy.ops.ldp.import_bvh(filepath=str(bvh), mass_kg=68.0) == {"FINISHED"}
    rig = bpy.context.view_layer.objects.active
    scene = bpy.context.scene
    assert (scene.render.fps, scene.render.fps_base) == (60, 1.0)
    scene.frame_end = 90
    scene.ldp.blend_in_frames = 0
    recorded = rig.animation_data.action
    _push(rig, kind="PRESET", preset="medium", direction_deg=0.0, start_frame=3)
    before = data_rows()
    before_joints = world_joints(rig, [1, 2, 15, 30])

    assert bpy.ops.ldp.bake() == {"FINISHED"}
    # The reaction starts from the recording's pose at the push (Blender frame 3 = BVH
    # frame 2); before it the recording plays.
    oracle = load_scene({
        "version": 1, "fps": 60, "frames": 88,
        "people": [{"name": rig.name, "mass_kg": 68, "pose": {"bvh": str(bvh), "frame": 2}}],
        "pushes": [{"person": rig.name, "start_frame": 0, "duration_frames": 12,
                    "preset": "medium", "direction_deg": 0, "height_m": 1.3}],
    })  # fmt: skip
    prediction = predictor.predict(oracle)
    _assert_matches(prediction, [rig], frame_start=3)
    np.testing.assert_allclose(world_joints(rig, [1, 2]), before_joints[:2], atol=1e-6)
    # The recorded action is untouched, on its own NLA track under the reaction.
    adt = rig.animation_data
    assert adt.action is None and rig.ldp.previous_action == recorded
    user, reaction = adt.nla_tracks
    assert (user.name, reaction.name) == (fresh.adapter.USER_TRACK, fresh.adapter.REACTION_TRACK)
    assert user.strips[0].action == recorded and not user.mute
    assert reaction.strips[0].action.name == f"{rig.name}.LDP"

    def keys(rows):  # the (action, data path, index, hash of the keys) rows of the recording
        return [r for r in rows if r[0] == recorded.name and len(r) == 4 and isinstance(r[2], int)]

    assert keys(data_rows()) == keys(before) and keys(before)
    baked_checksum = data_checksum()

    # A second bake replaces the first: same data, no new actions or tracks.
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    assert data_checksum() == baked_checksum
    assert sorted(a.name for a in bpy.data.actions) == sorted([recorded.name, f"{rig.name}.LDP"])

    assert bpy.ops.ldp.clear_bake() == {"FINISHED"}
    after = data_rows()
    extra = [r for r in after if r not in before]
    assert extra == [] and len(after) == len(before), str(extra)[:3000]
    np.testing.assert_allclose(world_joints(rig, [1, 2, 15, 30]), before_joints, atol=1e-6)


def test_clear_bake_restores_an_unanimated_character(fresh):
    a = _add("A", (0.0, 0.0))
    _push(a, kind="PRESET", start_frame=5)
    before = data_checksum()
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    assert data_checksum() != before
    assert bpy.ops.ldp.clear_bake() == {"FINISHED"}
    assert a.animation_data is None
    assert data_checksum() == before


def test_save_and_reopen_keeps_masses_pushes_and_keys(fresh, tmp_path):
    a = _add("A", (0.0, 0.0), mass=62.5)
    _push(a, kind="VECTOR", force_N=(250.0, 0.0, 0.0), start_frame=8, duration_frames=9)
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    joints = world_joints(a, [1, 40, 120])
    checksum = data_checksum()
    path = tmp_path / "baked.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    a = bpy.data.objects["A"]
    assert a.ldp.mass_kg == pytest.approx(62.5) and a.ldp.is_character and a.ldp.baked
    (push,) = bpy.context.scene.ldp.pushes
    assert (push.target, push.kind, push.start_frame, push.duration_frames) == (a, "VECTOR", 8, 9)
    assert tuple(push.force_N) == pytest.approx((250.0, 0.0, 0.0))
    assert data_checksum() == checksum
    np.testing.assert_allclose(world_joints(a, [1, 40, 120]), joints, atol=1e-6)


def test_a_new_push_lasts_a_fifth_of_a_second_at_any_frame_rate(fresh):
    """A preset is a force held for the push's duration: Add Push without a duration gives
    0.2 s at the scene's rate, not 12 frames whatever the rate (0.5 s at 24 fps)."""
    a = _add("A", (0.0, 0.0))
    scene = bpy.context.scene
    for fps, frames in ((60, 12), (30, 6), (24, 5)):
        scene.render.fps = fps
        _push(a, kind="PRESET", start_frame=5)
        assert (scene.ldp.pushes[-1].duration_frames, scene.ldp.pushes[-1].fps) == (frames, fps)
    _push(a, kind="PRESET", start_frame=5, duration_frames=9)
    assert scene.ldp.pushes[-1].duration_frames == 9


def test_cancelled_bake_changes_nothing(fresh, predictor):
    a = _add("A", (0.0, 0.0))
    _push(a, kind="PRESET", start_frame=5)
    before = data_checksum()
    job = fresh.bake.BakeJob(bpy.context.scene, predictor)
    job.cancel()
    job.start()
    with pytest.raises(fresh.runtime.LDPError, match="cancelled"):
        job.finish()
    assert data_checksum() == before


def test_exported_bvh_and_fbx_keep_the_baked_keys(fresh, tmp_path):
    a = _add("A", (0.5, 0.3), heading=30.0)
    _push(a, kind="PRESET", preset="strong", start_frame=3)
    scene = bpy.context.scene
    scene.frame_end = 60
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    frames = [1, 20, 45, 60]
    baked = world_joints(a, frames)
    bpy.ops.object.select_all(action="DESELECT")
    a.select_set(True)
    for child in a.children:
        child.select_set(True)
    bpy.context.view_layer.objects.active = a
    # BVH: millimetres and the FZJ channel order, read back by ldp_core (armature space).
    bvh = tmp_path / "a.bvh"
    assert bpy.ops.export_anim.bvh(
        filepath=str(bvh), global_scale=1000.0, root_transform_only=True, rotate_mode="ZYX",
        frame_start=1, frame_end=60,
    ) == {"FINISHED"}  # fmt: skip
    motion = read_bvh(bvh)
    world = np.array(a.matrix_world)
    exported = motion_positions(motion)[np.array(frames) - 1] @ world[:3, :3].T + world[:3, 3]
    np.testing.assert_allclose(exported, baked, atol=1e-5)
    # FBX: every key (no simplification), only the baked action; re-imported at frame 1.
    fbx = tmp_path / "a.fbx"
    assert bpy.ops.export_scene.fbx(
        filepath=str(fbx), use_selection=True, add_leaf_bones=False, bake_anim=True,
        bake_anim_use_nla_strips=False, bake_anim_use_all_actions=False,
        bake_anim_simplify_factor=0.0,
    ) == {"FINISHED"}  # fmt: skip
    existing = set(bpy.data.objects)
    assert bpy.ops.import_scene.fbx(filepath=str(fbx), anim_offset=0) == {"FINISHED"}
    (again,) = [o for o in bpy.data.objects if o not in existing and o.type == "ARMATURE"]
    np.testing.assert_allclose(world_joints(again, frames), baked, atol=1e-5)


def test_a_file_baked_before_the_nla_tracks_rebakes_and_clears(fresh, tmp_path):
    """A character baked the old way (the baked action active, the user's action stashed on
    a muted track): Bake reads the user's pose, and Clear Bake gives the file back."""
    bvh = tmp_path / "walker.bvh"
    _fzj_file(bvh)
    assert bpy.ops.ldp.import_bvh(filepath=str(bvh), mass_kg=68.0) == {"FINISHED"}
    rig = bpy.context.view_layer.objects.active
    bpy.context.scene.frame_end = 60
    _push(rig, kind="PRESET", preset="medium", start_frame=3)
    before = data_rows()
    user_joints = world_joints(rig, [1, 3, 20])
    # The old layout, as the add-on before the NLA tracks left it.
    recorded, slot = rig.animation_data.action, fresh.action_api.slot_identifier(rig)
    settings = rig.ldp
    settings.had_animation_data, settings.previous_action = True, recorded
    settings.previous_slot = slot
    for bone in rig.pose.bones:
        item = settings.saved_bones.add()
        item.name, item.rotation_mode = bone.name, bone.rotation_mode
        item.location, item.rotation_euler = bone.location, bone.rotation_euler
        item.rotation_quaternion, item.scale = bone.rotation_quaternion, bone.scale
    track = rig.animation_data.nla_tracks.new()
    track.name, track.mute = fresh.adapter.LEGACY_STASH_TRACK, True
    track.strips.new(recorded.name, 1, recorded)
    old = bpy.data.actions.new(f"{rig.name}.LDP")  # an empty stand-in for the old keys
    rig.animation_data.action = old
    settings.baked_action, settings.baked = old, True

    assert bpy.ops.ldp.bake() == {"FINISHED"}
    np.testing.assert_allclose(world_joints(rig, [1, 3]), user_joints[:2], atol=1e-5)
    assert [t.name for t in rig.animation_data.nla_tracks] == ["LDP animation", "LDP reaction"]
    assert bpy.ops.ldp.clear_bake() == {"FINISHED"}
    after = data_rows()
    extra = [r for r in after if r not in before]
    assert extra == [] and len(after) == len(before), str(extra)[:2000]
    np.testing.assert_allclose(world_joints(rig, [1, 3, 20]), user_joints, atol=1e-6)
