"""Bakes onto rigs of other conventions (Mixamo from FBX, UE5, SMPL-X, a −y-facing rig with
the FZJ names), each with an idle animation of its own, against the same push baked onto
the add-on's own rig of the same proportions, started from the same pose."""

from __future__ import annotations

import bpy
import numpy as np
import pytest

from . import rigs
from .helpers import _fcurves as _curves
from .helpers import assert_bake_refused, data_rows

START, END = 20, 60  # the push frame (the bake's first frame) and the last frame
FRAMES = range(1, END + 1)
PUSH = {"kind": "PRESET", "preset": "strong", "direction_deg": 60.0, "start_frame": START,
        "duration_frames": 12, "height_m": 1.3}  # fmt: skip
CHILD = {j: c for c, j in reversed(list(enumerate(rigs.PARENTS))) if j >= 0}  # first child


def _scene(blend_in=0):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, END
    scene.ldp.blend_in_frames = blend_in
    return scene


def _push(obj):
    with bpy.context.temp_override(active_object=obj, object=obj):
        assert bpy.ops.ldp.add_push(**PUSH) == {"FINISHED"}


def _state(obj, bones, frames):
    """World heads ``(F, n, 3)`` and rotations ``(F, n, 3, 3)`` of ``bones`` at ``frames``."""
    scene = bpy.context.scene
    current = scene.frame_current
    heads, rots = [], []
    for frame in frames:
        scene.frame_set(frame)
        mats = np.array([np.array(obj.matrix_world @ obj.pose.bones[b].matrix) for b in bones])
        heads.append(mats[:, :3, 3])
        lin = mats[:, :3, :3]
        rots.append(lin / np.linalg.norm(lin, axis=1, keepdims=True))
    scene.frame_set(current)
    return np.array(heads), np.array(rots)


def _basis(obj, bones, frames) -> np.ndarray:
    scene = bpy.context.scene
    current = scene.frame_current
    out = []
    for frame in frames:
        scene.frame_set(frame)
        out.append([np.array(obj.pose.bones[b].matrix_basis) for b in bones])
    scene.frame_set(current)
    return np.array(out)


def _angle_deg(a, b) -> np.ndarray:
    """Angles between rotations ``(..., 3, 3)``."""
    rel = np.swapaxes(a, -1, -2) @ b
    cos = np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    return np.degrees(np.arccos(cos))


def _direction_deg(a, b) -> np.ndarray:
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


def _reference(addon, source, mass, push=None):
    """The add-on's own rig made from ``source`` (the target's pose at the push), baked alone
    with the same push (``PUSH`` or ``push``); its joints' heads and rotations over
    ``FRAMES``."""
    ref = addon.rig.build_character(bpy.context, "Reference", source, mass)
    bpy.context.scene.ldp.pushes.clear()
    with bpy.context.temp_override(active_object=ref, object=ref):
        assert bpy.ops.ldp.add_push(**(push or PUSH)) == {"FINISHED"}
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    return _state(ref, [f"joint_{j}" for j in range(22)], FRAMES)


def _check_follows(got, ref, what, twist_free=()):
    """From the push on, the rig follows the own rig: joints within 1 cm, every segment's
    direction and every bone's rotation since the push frame within 5° (of the joints
    ``twist_free`` only the direction: a rig that twists them itself)."""
    heads, rots = got[0][START - 1 :], got[1][START - 1 :]
    ref_heads, ref_rots = ref[0][START - 1 :], ref[1][START - 1 :]
    travel = np.linalg.norm(ref_heads[-1, 0, :2] - ref_heads[0, 0, :2])
    assert travel > 0.05, f"{what}: the push should move the character ({travel:.3f} m)"
    hip = np.linalg.norm(heads[:, 0] - ref_heads[:, 0], axis=-1).max()
    assert hip < 0.01, f"{what}: hip path off by {hip:.4f} m"
    joints = np.linalg.norm(heads - ref_heads, axis=-1).max()
    assert joints < 0.01, f"{what}: joints off by {joints:.4f} m"
    for j, c in CHILD.items():
        err = _direction_deg(heads[:, c] - heads[:, j], ref_heads[:, c] - ref_heads[:, j]).max()
        assert err < 5.0, f"{what}: segment {j}→{c} direction off by {err:.2f}°"
    delta = rots @ np.swapaxes(rots[:1], -1, -2)
    ref_delta = ref_rots @ np.swapaxes(ref_rots[:1], -1, -2)
    err = _angle_deg(delta, ref_delta).max(axis=0)
    err[list(twist_free)] = 0.0
    assert err.max() < 5.0, f"{what}: bone rotations off by up to {err.max():.2f}° ({err})"
    # Feet: no foot joint under the floor; planted feet stay planted (< 1 cm).
    feet = heads[:, [16, 17, 20, 21]]
    assert feet[..., 2].min() > -0.005, f"{what}: a foot joint under the floor"
    ref_feet = ref_heads[:, [16, 17, 20, 21]]
    still = np.linalg.norm(np.diff(ref_feet, axis=0), axis=-1) < 1e-3  # (F - 1, 4)
    for k in range(4):
        run = np.flatnonzero(still[:, k])
        if run.size:
            moved = np.linalg.norm(feet[run + 1, k] - feet[run[0], k], axis=-1)
            drift = np.linalg.norm(ref_feet[run + 1, k] - ref_feet[run[0], k], axis=-1)
            assert (moved - drift).max() < 0.01, f"{what}: a planted foot slides"


CASES = {  # preset: (height m, legs, arms, arm lift deg, mass kg; 0 = from the height)
    "mixamo": (1.80, 1.0, 1.0, 80.0, 80.0),
    "ue5": (1.72, 1.08, 0.95, 35.0, 70.0),
    "smpl": (1.55, 0.95, 1.05, 80.0, 0.0),
}


@pytest.mark.parametrize("preset", sorted(CASES))
def test_bake_onto_a_rig_of_another_convention(fresh, preset):
    height, legs, arms, lift, mass = CASES[preset]
    _scene()
    convention = rigs.CONVENTIONS[preset]()
    bones = rigs.preset_bones(preset)
    target = rigs.build("Hero", convention, rigs.body_joints(height, legs, arms, lift))
    unmapped = [name for name, _, _ in convention.extra]
    rigs.idle(target, bones, unmapped)
    target.ldp.is_character, target.ldp.mass_kg = True, mass
    _push(target)
    action = target.animation_data.action
    bpy.context.scene.frame_set(1)  # the pose as animated (keying left frame 60's values)
    before = data_rows()
    user = _state(target, bones, FRAMES)
    user_unmapped = _basis(target, unmapped, FRAMES)
    bpy.context.scene.frame_set(START)
    source = fresh.adapter.read_pose(target, 1.0 / 60.0)
    bpy.context.scene.frame_set(1)

    assert bpy.ops.ldp.bake() == {"FINISHED"}
    got = _state(target, bones, FRAMES)
    # The source pose is the rig's animated pose at the push: same joint positions.
    np.testing.assert_allclose(got[0][START - 1], user[0][START - 1], atol=1e-5)
    # Before the push the rig plays its own animation; unmapped bones keep theirs throughout.
    np.testing.assert_allclose(got[0][: START - 1], user[0][: START - 1], atol=1e-5)
    np.testing.assert_allclose(_basis(target, unmapped, FRAMES), user_unmapped, atol=1e-5)
    assert target.animation_data.nla_tracks[0].strips[0].action == action
    # Clear Bake gives the file back as it was.
    assert bpy.ops.ldp.clear_bake() == {"FINISHED"}
    after = data_rows()
    extra = [r for r in after if r not in before]
    missing = [r for r in before if r not in after]
    assert extra == [] and len(after) == len(before), (str(extra)[:800], str(missing)[:800])

    target.ldp.is_character = False
    weight = mass or fresh.retarget.mass_from_height(fresh.adapter.head_height(source))
    _check_follows(got, _reference(fresh, source, weight), preset)


@pytest.mark.parametrize("preset", ["mixamo", "smpl"])
def test_the_reaction_blends_in_from_the_rigs_animation(fresh, preset):
    _scene(blend_in=0)
    bones = rigs.preset_bones(preset)
    target = rigs.build("Hero", rigs.CONVENTIONS[preset](), rigs.body_joints(1.75))
    rigs.idle(target, bones, [])
    # The arm's keys as −q, or its Euler angles one turn further (the same rotations): the
    # blend must not go the long way round.
    prop = "rotation_quaternion" if preset == "mixamo" else "rotation_euler"
    path = f'pose.bones["{bones[7]}"].{prop}'
    for curve in _curves(target.animation_data.action):
        if curve.data_path == path and (preset == "mixamo" or curve.array_index == 0):
            for point in curve.keyframe_points:
                for handle in (point.co, point.handle_left, point.handle_right):
                    handle[1] = -handle[1] if preset == "mixamo" else handle[1] + 2 * np.pi
    target.ldp.is_character, target.ldp.mass_kg = True, 75.0
    _push(target)
    user = _state(target, bones, FRAMES)[0]
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    sharp = _state(target, bones, FRAMES)[0]
    bpy.context.scene.ldp.blend_in_frames = 6
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    soft = _state(target, bones, FRAMES)[0]
    np.testing.assert_allclose(soft[: START + 6 - 1], np.concatenate(
        [user[: START], soft[START : START + 5]]), atol=1e-5)  # fmt: skip
    np.testing.assert_allclose(soft[START + 6 - 1 :], sharp[START + 6 - 1 :], atol=1e-5)
    mid = START + 3 - 1  # influence 0.5
    gap = np.linalg.norm(sharp[mid] - user[mid], axis=-1)
    moved = gap > 1e-3
    assert moved.any()
    to_user = np.linalg.norm(soft[mid] - user[mid], axis=-1)[moved]
    to_sharp = np.linalg.norm(soft[mid] - sharp[mid], axis=-1)[moved]
    assert np.all(to_user < gap[moved]) and np.all(to_sharp < gap[moved])


def test_a_rig_with_a_missing_joint_is_refused_with_the_list(fresh):
    _scene()
    bones = rigs.preset_bones("mixamo")
    bones[12] = "mixamorig:LeftElbow"  # instead of mixamorig:LeftForeArm
    extra = rigs.mixamo()
    extra.extra = ()
    target = rigs.build("Hero", extra, rigs.body_joints(1.8), bones)
    target.ldp.is_character = True
    _push(target)
    assert_bake_refused(
        r"armature 'Hero': no bone map fits this rig "
        r"\(closest preset 'mixamo' lacks 1 of the 14 joints every rig needs: "
        r"l_forearm\); map them"
    )


def test_a_rig_without_toe_bones(fresh):
    """No toe bones (many rigs): the toe joints sit at the foot bones' tails."""
    _scene()
    bones = rigs.preset_bones("mixamo")
    target = rigs.build("Hero", rigs.mixamo(), rigs.body_joints(1.75))
    bpy.context.view_layer.objects.active = target
    bpy.ops.object.mode_set(mode="EDIT")
    for toe in (bones[17], bones[21]):
        target.data.edit_bones.remove(target.data.edit_bones[toe])
    bpy.ops.object.mode_set(mode="OBJECT")
    rigs.idle(target, bones, [])
    target.ldp.is_character, target.ldp.mass_kg = True, 75.0
    _push(target)
    bpy.context.scene.frame_set(START)
    source = fresh.adapter.read_pose(target, 1.0 / 60.0)
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    mapped = bones[:17] + bones[18:21]
    heads = _state(target, mapped, FRAMES)
    tails = []
    for frame in FRAMES:
        bpy.context.scene.frame_set(frame)
        tails.append([tuple(target.matrix_world @ target.pose.bones[b].tail) for b in
                      (bones[16], bones[20])])  # fmt: skip
    order = list(range(17)) + [17] + list(range(18, 21)) + [21]
    got_heads = np.concatenate([heads[0][:, :17], np.array(tails)[:, :1], heads[0][:, 17:],
                                np.array(tails)[:, 1:]], axis=1)  # fmt: skip
    rots = np.concatenate([heads[1][:, :17], heads[1][:, 16:17], heads[1][:, 17:],
                           heads[1][:, 19:20]], axis=1)  # fmt: skip
    assert order == list(range(22))
    target.ldp.is_character = False
    _check_follows((got_heads, rots), _reference(fresh, source, 75.0), "no toes")


def test_regression_minus_y_facing_rig_with_the_fzj_names(fresh):
    """A rig named joint_0 … joint_21 whose rest pose faces −y (Blender's usual front):
    once baked "successfully" with broken limbs (rest offsets read in the armature's axes)."""
    _scene()
    convention = rigs.Convention("ldp", data=rigs._rz(-90.0), roll_seed=4)
    target = rigs.build("Hero", convention, rigs.body_joints(1.7, arm_lift_deg=0.0))
    target.ldp.is_character, target.ldp.mass_kg = True, 72.0
    _push(target)
    bpy.context.scene.frame_set(START)
    source = fresh.adapter.read_pose(target, 1.0 / 60.0)
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    got = _state(target, [f"joint_{j}" for j in range(22)], FRAMES)
    target.ldp.is_character = False
    _check_follows(got, _reference(fresh, source, 72.0), "minus-y")


def test_bone_map_detect_edit_export_import(fresh, tmp_path):
    """The panel's bone-map operators: detect stores the map on the armature, an edited
    entry is used (and checked), export and import round-trip it as JSON."""
    _scene()
    target = rigs.build("Hero", rigs.ue5(), rigs.body_joints(1.7))
    target.ldp.is_character, target.ldp.mass_kg = True, 70.0
    bpy.context.view_layer.objects.active = target
    assert bpy.ops.ldp.detect_bone_map() == {"FINISHED"}
    stored = {e.name: e.bone for e in target.ldp.bone_map}
    assert target.ldp.bone_map_name == "Unreal Engine 5 mannequin"
    assert stored["spine_3"] == "spine_05" and stored["l_toe"] == "ball_l" and len(stored) == 22
    path = tmp_path / "hero.json"
    assert bpy.ops.ldp.export_bone_map(filepath=str(path)) == {"FINISHED"}
    assert bpy.ops.ldp.clear_bone_map() == {"FINISHED"} and len(target.ldp.bone_map) == 0
    assert bpy.ops.ldp.import_bone_map(filepath=str(path)) == {"FINISHED"}
    assert {e.name: e.bone for e in target.ldp.bone_map} == stored
    # An edit the hierarchy cannot take is refused with the bone and joint named.
    entry = next(e for e in target.ldp.bone_map if e.name == "r_forearm")
    entry.bone = "thigh_twist_01_l"
    _push(target)
    with pytest.raises(RuntimeError, match=r"bone 'thigh_twist_01_l' \(r_forearm\) is not "
                       r"below 'upperarm_r' \(r_upper_arm\); fix the bone map"):  # fmt: skip
        bpy.ops.ldp.bake()
    entry.bone = "lowerarm_r"
    assert bpy.ops.ldp.bake() == {"FINISHED"}


def test_a_rig_through_blenders_fbx_exporter_and_importer(fresh, tmp_path):
    """The Mixamo rig and its idle animation written as FBX and read back by Blender's own
    importer (its axes, 0.01 scale, bone orientations, leaf bones): bakes as the own rig."""
    _scene()
    bones = rigs.preset_bones("mixamo")
    convention = rigs.mixamo()
    convention.parent_matrix = None
    source_rig = rigs.build("Hero", convention, rigs.body_joints(1.78))
    rigs.idle(source_rig, bones, ["mixamorig:RightHandIndex1"])
    bpy.ops.object.select_all(action="DESELECT")
    source_rig.select_set(True)
    path = tmp_path / "hero.fbx"
    assert bpy.ops.export_scene.fbx(
        filepath=str(path), use_selection=True, bake_anim=True,
        bake_anim_use_nla_strips=False, bake_anim_use_all_actions=False,
    ) == {"FINISHED"}  # fmt: skip
    bpy.data.objects.remove(source_rig)
    assert bpy.ops.import_scene.fbx(filepath=str(path)) == {"FINISHED"}
    (target,) = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    assert target.animation_data and target.animation_data.action
    _scene()
    target.ldp.is_character, target.ldp.mass_kg = True, 75.0
    _push(target)
    bpy.context.scene.frame_set(START)
    source = fresh.adapter.read_pose(target, 1.0 / 60.0)
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    got = _state(target, bones, FRAMES)
    target.ldp.is_character = False
    _check_follows(got, _reference(fresh, source, 75.0), "fbx")


def test_a_hip_bone_without_local_location_is_refused(fresh):
    _scene()
    target = rigs.build("Hero", rigs.smpl(), rigs.body_joints(1.7))
    target.data.bones["pelvis"].use_local_location = False
    target.ldp.is_character = True
    _push(target)
    assert_bake_refused(r"the hip bone 'pelvis' carries the root motion")


def test_a_bystander_that_is_never_touched_keeps_its_own_animation(fresh):
    _scene()
    hero = rigs.build("Hero", rigs.mixamo(), rigs.body_joints(1.8))
    idle = rigs.build("Idle", rigs.placed(rigs.smpl(), (4.0, 4.0)), rigs.body_joints(1.6))
    bones = rigs.preset_bones("smpl")
    rigs.idle(idle, bones, [])
    for obj in (hero, idle):
        obj.ldp.is_character, obj.ldp.mass_kg = True, 70.0
    _push(hero)
    bpy.context.scene.frame_set(1)
    user = _state(idle, bones, FRAMES)[0]
    assert np.abs(user[START + 10] - user[START]).max() > 0.005, "the idle moves on its own"
    for _ in range(2):  # a second bake keeps it so
        assert bpy.ops.ldp.bake() == {"FINISHED"}
        np.testing.assert_allclose(_state(idle, bones, FRAMES)[0], user, atol=1e-5)
        assert idle.animation_data.nla_tracks["LDP reaction"].mute


@pytest.mark.parametrize("height", [1.2, 2.0])
def test_characters_outside_the_models_statures_bake(fresh, height):
    """A 1.2 m and a 2.0 m Mixamo rig (head joints at 1.10 and 1.84 m, outside the physics'
    1.385–1.782 m): predicted scaled into the range and scaled back; it follows the same push
    on the own rig of its proportions (the same scaling), its feet stay on the floor and
    planted, and its reaction is the in-range body's scaled by the leg-length ratio."""
    _scene()
    target = rigs.build("Hero", rigs.mixamo(), rigs.body_joints(height / 1.08 / 0.92))
    target.ldp.is_character, target.ldp.mass_kg = True, 70.0
    push = dict(PUSH, height_m=0.72 * height)  # at the chest, whatever the size
    with bpy.context.temp_override(active_object=target, object=target):
        assert bpy.ops.ldp.add_push(**push) == {"FINISHED"}
    bpy.context.scene.frame_set(START)
    source = fresh.adapter.read_pose(target, 1.0 / 60.0)
    from ldp_core.scene import LIMITS

    stature = fresh.bake.stature(source)
    assert not LIMITS.min_height_m <= stature <= LIMITS.max_height_m, stature
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    bones = rigs.preset_bones("mixamo")
    got = _state(target, bones, FRAMES)
    target.ldp.is_character = False
    ref = _reference(fresh, source, 70.0, push)
    _check_follows(got, ref, f"{height} m")
    # The same body scaled into the range, predicted directly: the bake is it scaled back.
    scaled, scale, centre = fresh.bake.into_stature_range(source)
    assert abs(scale - 1.0) > 0.03, scale
    from ldp_core.scene import load_scene

    push = {k: v for k, v in push.items() if k not in ("start_frame", "kind")}
    push.update(person="Solo", start_frame=0, height_m=push["height_m"] * scale)
    scene = load_scene({"version": 1, "fps": 60, "frames": END - START + 1,
                        "people": [{"name": "Solo", "mass_kg": 70.0, "pose": scaled}],
                        "pushes": [push]})  # fmt: skip
    predictor = fresh.runtime.predictor(bpy.context)
    direct = fresh.bake.from_stature_range(predictor.predict(scene).motions["Solo"], scale, centre)
    from ldp_core.kinematics import motion_positions

    np.testing.assert_allclose(got[0][START - 1 :, 0], motion_positions(direct)[:, 0], atol=1e-4)


def test_an_edited_bone_map_is_saved_in_the_blend(fresh, tmp_path):
    """A rig no preset fits: its map imported from JSON, the one joint the file does not find
    picked in the panel's list, the file saved and reopened: the map is still there (names
    and entries) and the bake uses it; Clear Bake gives the reopened file back."""
    _scene()
    bones = [b.replace("mixamorig:", "Bip_") for b in rigs.preset_bones("mixamo")]
    bones[8] = "Bip_Elbow_R"  # the file below calls it Bip_RightForeArm
    convention = rigs.mixamo()
    convention.extra = ()
    target = rigs.build("Hero", convention, rigs.body_joints(1.75), bones)
    target.ldp.is_character, target.ldp.mass_kg = True, 72.0
    rigs.idle(target, bones, [])
    _push(target)
    with pytest.raises(RuntimeError, match=r"armature 'Hero': no bone map fits this rig"):
        bpy.ops.ldp.bake()
    path = tmp_path / "bip.json"
    names = [b.replace("Bip_Elbow_R", "Bip_RightForeArm") for b in bones]
    path.write_text(fresh.bone_maps.BoneMap("Bip", tuple(names)).to_json())
    bpy.context.view_layer.objects.active = target
    assert bpy.ops.ldp.import_bone_map(filepath=str(path)) == {"FINISHED"}
    with pytest.raises(RuntimeError, match=r"armature 'Hero': its bone map lacks 1 of the 14 "
                       r"joints every rig needs: r_forearm; pick the bones in the LDP "
                       r"panel"):  # fmt: skip
        bpy.ops.ldp.bake()
    next(e for e in target.ldp.bone_map if e.name == "r_forearm").bone = "Bip_Elbow_R"
    saved = tmp_path / "hero.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(saved))
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=str(saved), load_ui=False, use_scripts=False)
    target = bpy.data.objects["Hero"]
    stored = {e.name: e.bone for e in target.ldp.bone_map}
    assert target.ldp.bone_map_name == "Bip"
    assert [stored[k] for k in fresh.bone_maps.JOINT_KEYS] == bones
    assert fresh.adapter.bone_map(target) == ("Bip", tuple(bones))
    bpy.context.scene.frame_set(1)
    before = data_rows()
    hips = _state(target, bones[:1], FRAMES)[0]
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    baked = _state(target, bones[:1], FRAMES)[0]
    np.testing.assert_allclose(baked[: START - 1], hips[: START - 1], atol=1e-5)
    assert np.linalg.norm(baked[-1, 0, :2] - hips[-1, 0, :2]) > 0.05, "the push moves it"
    assert bpy.ops.ldp.clear_bake() == {"FINISHED"}
    after = data_rows()
    assert [r for r in after if r not in before] == [] and len(after) == len(before)
