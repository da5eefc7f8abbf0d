"""Pure add-on helpers (numpy only, no bpy): the push arrow, the retargeting math (rest-frame
alignment, quaternions, Euler angles) and bone maps."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from ldp_core.kinematics import global_rotations, motion_positions
from ldp_core.rotations import euler_zyx_deg_to_matrix
from ldp_core.scene import default_pose
from ldp_core.skeleton import PARENTS

ADDON = Path(__file__).resolve().parents[2] / "blender_addon"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"ldp_addon_{name}", ADDON / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


arrow = _load("arrow")
retarget = _load("retarget")
bone_maps = _load("bone_maps")
pushes = _load("pushes")


def _quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


@pytest.mark.parametrize("direction", [(1, 0, 0), (0, -3, 0), (1, 1, 0.5), (0, 0, 2)])
def test_arrow_points_at_contact_along_force(direction):
    tip = np.array([0.5, -1.0, 1.3])
    lines = arrow.arrow_lines(tip, direction, 0.8)
    axis = np.asarray(direction, float) / np.linalg.norm(direction)
    assert lines.shape == (10, 3)
    tail, shaft_tip = lines[0], lines[1]
    np.testing.assert_allclose(shaft_tip, tip)
    np.testing.assert_allclose(tip - tail, 0.8 * axis, atol=1e-12)
    barbs = lines[3::2]
    np.testing.assert_allclose(lines[2::2], np.repeat(tip[None], 4, axis=0))
    # Every barb lies behind the tip, at the head's length along the axis, off the axis.
    along = (tip - barbs) @ axis
    np.testing.assert_allclose(along, arrow.HEAD_FRACTION * 0.8, atol=1e-12)
    off = np.linalg.norm((tip - barbs) - along[:, None] * axis, axis=1)
    expected = along * np.tan(np.radians(arrow.HEAD_HALF_ANGLE_DEG))
    np.testing.assert_allclose(off, expected, atol=1e-12)
    # The four barbs span two perpendicular planes through the axis.
    spread = barbs - barbs.mean(axis=0)
    assert abs(spread[0] @ spread[2]) < 1e-12


@pytest.mark.parametrize(
    "tip, direction, length",
    [((0, 0, 0), (0, 0, 0), 1.0), ((0, 0, np.nan), (1, 0, 0), 1.0), ((0, 0, 0), (1, 0, 0), 0.0)],
)
def test_arrow_rejects_degenerate_input(tip, direction, length):
    with pytest.raises(ValueError):
        arrow.arrow_lines(tip, direction, length)


def test_quaternion_round_trip_and_continuity():
    rng = np.random.default_rng(3)
    angles = rng.uniform(-180, 180, size=(400, 3))
    angles[:4] = [[180, 0, 0], [0, 90, 0], [0, 0, 180], [90, 0, 180]]  # near the branch edges
    mats = euler_zyx_deg_to_matrix(angles)
    quats = retarget.quaternions(mats)
    np.testing.assert_allclose(np.linalg.norm(quats, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(_quat_to_matrix(quats), mats, atol=1e-12)
    # A slow rotation sampled with random sign flips is made continuous (dot >= 0).
    path = euler_zyx_deg_to_matrix(np.stack([np.linspace(0, 720, 200)] * 3, axis=-1))
    raw = retarget.matrix_to_quaternion(path) * rng.choice([-1.0, 1.0], size=(200, 1))
    smooth = retarget.make_continuous(raw)
    assert np.all(np.sum(smooth[1:] * smooth[:-1], axis=-1) >= 0)
    np.testing.assert_allclose(_quat_to_matrix(smooth), path, atol=1e-12)


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_euler_round_trip_every_order(order):
    rng = np.random.default_rng(5)
    angles = rng.uniform(-1.4, 1.4, size=(300, 3))
    mats = retarget.euler_to_matrix(angles, order)
    np.testing.assert_allclose(retarget.matrix_to_euler(mats, order), angles, atol=1e-9)
    # Blender's order: 'XYZ' rotates about X first (R = Rz · Ry · Rx).
    x, z = (
        retarget.euler_to_matrix([0.3, 0, 0], "XYZ"),
        retarget.euler_to_matrix([0, 0, 0.5], "XYZ"),
    )
    both = retarget.euler_to_matrix([0.3, 0, 0.5], "XYZ")
    np.testing.assert_allclose(both, z @ x, atol=1e-12)


def _random_rotations(rng, n):
    q = rng.normal(size=(n, 4))
    return retarget.quaternion_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))


def test_retargeting_through_any_rest_pose_reproduces_joints_and_directions():
    """A rig with another rest pose (T-pose), axes (bone rolls, Y-up), facing and scale:
    the source Motion puts the FZJ joints on the rig's bone heads, and following a motion
    keeps every bone's direction locked to its FZJ bone."""
    rng = np.random.default_rng(11)
    body = default_pose(1.8)
    # The rig's rest: the FZJ body with its arms raised to a T-pose, turned to face -y.
    angles = np.zeros((22, 3))
    angles[7, 2], angles[11, 2] = -80.0, 80.0  # (z, y, x) columns: about x, arms out sideways
    rest_local = euler_zyx_deg_to_matrix(angles)
    turn = euler_zyx_deg_to_matrix(np.array([-90.0, 0.0, 0.0]))
    rest_local[0] = turn
    from ldp_core.bvh import Motion

    rest_motion = Motion(body.offsets, np.array([[0.3, -0.2, 1.0]]), rest_local[None])
    rest_heads = motion_positions(rest_motion)[0]
    rest_glob = global_rotations(rest_local)
    rolls = _random_rotations(rng, 22)  # any bone axes: bone frame = joint frame · roll
    rest_bones = rest_glob @ rolls
    ref = default_pose().offsets
    align = retarget.alignment(rest_heads, rest_bones, ref)
    # A pose of the rig: joints rotated a little (its own animation), bones rigid.
    pose_local = rest_local @ euler_zyx_deg_to_matrix(rng.uniform(-20, 20, size=(22, 3)))
    pose_motion = Motion(body.offsets, np.array([[0.5, 0.1, 1.0]]), pose_local[None])
    pose_heads = motion_positions(pose_motion)[0]
    pose_bones = global_rotations(pose_local) @ rolls
    source = retarget.source_motion(pose_heads, pose_bones, align, 1 / 60)
    np.testing.assert_allclose(motion_positions(source)[0], pose_heads, atol=1e-9)
    # The FZJ rest frames: facing -y means the FZJ +x maps to world -y.
    frames = retarget.rest_frames(rest_heads, ref)
    np.testing.assert_allclose(frames[0][:, 0], [0, -1, 0], atol=0.05)
    # The rig's arms are horizontal at rest: the FZJ upper arm (pointing down) is swung up.
    arm = frames[7] @ ref[8]
    direction = (rest_heads[8] - rest_heads[7]) / np.linalg.norm(rest_heads[8] - rest_heads[7])
    np.testing.assert_allclose(arm / np.linalg.norm(arm), direction, atol=1e-9)
    # Follow a motion: each bone direction (its rest child vector in bone axes) stays on the
    # FZJ bone of the moved skeleton.
    moved = euler_zyx_deg_to_matrix(rng.uniform(-40, 40, size=(5, 22, 3))) @ source.rotations
    motion = Motion(source.offsets, np.repeat(source.root_positions, 5, 0), moved)
    bones = retarget.target_rotations(motion, align)
    heads = motion_positions(motion)
    for j in range(1, 22):
        p = PARENTS[j]
        rest_vector = rest_bones[p].T @ (rest_heads[j] - rest_heads[p])
        np.testing.assert_allclose(bones[:, p] @ rest_vector, heads[:, j] - heads[:, p],
                                   atol=1e-9)  # fmt: skip


def test_own_rig_is_not_retargeted():
    """The add-on's own rig (rest = the FZJ offsets, no rotation): identity alignment."""
    body = default_pose()
    heads = motion_positions(Motion_rest(body))[0]
    frames = retarget.rest_frames(heads, body.offsets)
    np.testing.assert_allclose(frames, np.broadcast_to(np.eye(3), (22, 3, 3)), atol=1e-9)


def Motion_rest(body):  # noqa: N802 - a tiny local constructor
    from ldp_core.bvh import Motion

    return Motion(body.offsets, np.zeros((1, 3)), np.broadcast_to(np.eye(3), (1, 22, 3, 3)))


def test_mass_from_height():
    assert retarget.mass_from_height(1.58) == pytest.approx(22.0 * (1.08 * 1.58) ** 2)


def test_presets_detect_their_rigs_and_say_what_is_missing():
    table = bone_maps.presets()
    assert set(table) == {"ldp", "mixamo", "rigify", "smpl", "ue5"}
    for key, preset in table.items():
        assert len(preset.bones) == 22 and all(preset.bones), key
        assert bone_maps.detect([*preset.bones, "finger_1", "prop"]) == (key, preset.bones)
    # Another Mixamo namespace is matched; the bones come back as the rig names them.
    names = [b.replace("mixamorig:", "mixamorig1:") for b in table["mixamo"].bones]
    assert bone_maps.detect(names) == ("mixamo", tuple(names))
    # A rig without the left foot and toe: the closest preset and the missing joints.
    partial = [b for b in table["ue5"].bones if b not in ("foot_l", "ball_l")]
    with pytest.raises(bone_maps.BoneMapError, match=r"closest preset 'ue5' lacks 1 of the 14 "
                       r"joints every rig needs: l_foot\); map them in the LDP panel"):  # fmt: skip
        bone_maps.detect(partial)
    # Leaf joints may be absent: no toe bones, no head bone.
    key, bones = bone_maps.detect([b for b in table["smpl"].bones if b not in ("left_foot",
                                   "right_foot", "head")])  # fmt: skip
    assert key == "smpl" and (bones[5], bones[17], bones[21]) == ("", "", "")


def test_a_map_with_controls_round_trips_and_checks_them(tmp_path):
    """The Rigify preset keys controls: JSON export/import keeps them; a map stored on a rig
    (joint → bone only) finds them again by its name; bad control fields are refused."""
    rigify = bone_maps.presets()["rigify"]
    assert rigify.controls[0] == "spine_fk" and rigify.root_control == "torso"
    assert [s[:3] for s in rigify.switches][0] == ("upper_arm_parent.R", "IK_FK", 1.0)
    path = tmp_path / "rig.json"
    path.write_text(rigify.to_json())
    assert bone_maps.load(path) == rigify
    assert bone_maps.with_controls("Rigify") is rigify and bone_maps.with_controls("rigify")
    assert bone_maps.with_controls("mixamo") is None
    data = json.loads(rigify.to_json())
    data["controls"].pop("l_toe")
    path.write_text(json.dumps(data))
    with pytest.raises(bone_maps.BoneMapError, match="controls: expected an object with a "
                       "control bone for each of the 22 joints"):  # fmt: skip
        bone_maps.load(path)
    data = json.loads(rigify.to_json())
    data["switches"][1]["value"] = "FK"
    path.write_text(json.dumps(data))
    with pytest.raises(bone_maps.BoneMapError, match=r"switches\[1\]: expected"):
        bone_maps.load(path)


def test_bone_map_json_round_trip_and_errors(tmp_path):
    preset = bone_maps.presets()["smpl"]
    path = tmp_path / "map.json"
    path.write_text(preset.to_json())
    assert bone_maps.load(path) == preset
    data = json.loads(preset.to_json())
    data["bones"]["tail"] = "tail_01"
    path.write_text(json.dumps(data))
    with pytest.raises(bone_maps.BoneMapError, match="unknown joint 'tail'"):
        bone_maps.load(path)
    data["bones"].pop("tail")
    data["bones"]["head"] = data["bones"]["neck"]
    path.write_text(json.dumps(data))
    with pytest.raises(bone_maps.BoneMapError, match="'neck' is mapped to two joints"):
        bone_maps.load(path)


def test_the_source_pose_has_the_fzj_joint_rotations_whatever_the_rest_pose():
    """A T-pose rig facing −y, posed like the FZJ body: the Motion handed to the core has
    the FZJ body's joint rotations (what the networks were trained on), not the rig's."""
    from ldp_core.bvh import Motion

    rng = np.random.default_rng(2)
    body = default_pose(1.75)
    turn = euler_zyx_deg_to_matrix(np.array([-90.0, 0.0, 0.0]))
    angles = np.zeros((22, 3))
    angles[7, 2], angles[11, 2] = -80.0, 80.0  # (z, y, x) columns: about x, arms out sideways
    rest_local = euler_zyx_deg_to_matrix(angles)
    rest_local[0] = turn
    rest = Motion(body.offsets, np.zeros((1, 3)), rest_local[None])
    rolls = _random_rotations(rng, 22)
    rest_bones = global_rotations(rest_local) @ rolls
    align = retarget.alignment(motion_positions(rest)[0], rest_bones, default_pose().offsets)
    pose_local = body.rotations[0].copy()
    pose_local[0] = turn @ pose_local[0]
    pose = Motion(body.offsets, np.array([[1.0, 2.0, 1.0]]), pose_local[None])
    truth = global_rotations(pose_local)
    source = retarget.source_motion(
        motion_positions(pose)[0], truth @ rolls, align, body.frame_time
    )
    rel = np.swapaxes(global_rotations(source.rotations[0]), -1, -2) @ truth
    angle = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1, 1)))
    assert angle.max() < 3.0, angle.round(2)
    np.testing.assert_allclose(motion_positions(source)[0], motion_positions(pose)[0], atol=1e-9)


def test_closest_preset_for_detect_bone_map():
    table = bone_maps.presets()
    smpl = list(table["smpl"].bones)
    assert bone_maps.closest(smpl) == ("smpl", tuple(smpl), [])
    partial = smpl[:20]  # no left ankle, no left foot
    key, bones, missing = bone_maps.closest(partial)
    assert (key, missing) == ("smpl", ["l_foot", "l_toe"]) and bones[20:] == ("", "")
    missing = bone_maps.closest(smpl, "ue5")[2]  # another rig: both have "pelvis", "head"
    assert "hips" not in missing and missing[0] == "spine_1" and len(missing) == 20
    with pytest.raises(bone_maps.BoneMapError, match="unknown bone map preset 'maya'"):
        bone_maps.closest(smpl, "maya")


def test_rest_frame_is_where_every_joint_stays_slow_to_the_end():
    """Blend Back starts where the character stays at rest: after the last frame any joint
    moves at REST_SPEED or faster; never while it still moves at the end."""
    frames, dt = 120, 1.0 / 60.0
    pos = np.zeros((frames, 22, 3))
    pos[:50, 3, 0] = np.linspace(0.0, 0.5, 50)  # 0.6 m/s until frame 49
    pos[50:, 3, 0] = 0.5 + 1e-4 * np.arange(frames - 50)  # creeping at 0.006 m/s
    assert retarget.rest_frame(pos, dt) == 50
    assert retarget.rest_frame(pos, dt, after=70) == 71
    pos[-1, 7, 2] += 0.01  # a jerk in the last frame: not at rest
    assert retarget.rest_frame(pos, dt) is None
    assert retarget.rest_frame(np.zeros((10, 22, 3)), dt) == 1


def _view(pitch_deg: float, yaw_deg: float) -> np.ndarray:
    """A view's rotation: Blender's camera looks along its −z with +y up; pitch 0 looks
    straight down, 90 level; then turned by yaw about world z."""
    p, y = np.radians(pitch_deg), np.radians(yaw_deg)
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(p), -np.sin(p)], [0.0, np.sin(p), np.cos(p)]])
    turn = np.array([[np.cos(y), -np.sin(y), 0.0], [np.sin(y), np.cos(y), 0.0], [0.0, 0.0, 1.0]])
    return turn @ tilt


@pytest.mark.parametrize("yaw", [0.0, 35.0, 120.0, -150.0])
def test_a_push_from_a_view_points_where_the_view_looks_even_from_straight_above(yaw):
    # Level and tilted views push along their forward axis; the straight-down top view
    # (no horizontal forward part: atan2(0, 0) used to give +x) towards the screen's up.
    for pitch in (0.0, 1e-9, 30.0, 60.0, 90.0):
        got = pushes.view_direction_deg(_view(pitch, yaw))
        assert abs((got - (yaw + 90.0) + 180.0) % 360.0 - 180.0) < 1e-6, (pitch, got)
