"""The one adapter between Blender armatures and ``ldp_core`` arrays.

Reads an armature with the 22-joint FZJ hierarchy (bones ``joint_0 … joint_21``) into a
one-frame ``ldp_core.bvh.Motion`` in world coordinates, and writes predicted Motions back
as keyframes (root location + bone quaternions, in bulk) into a new Action per character,
keeping what was there before so that ``clear_bake`` restores it. No other add-on module
touches ``pose.bones`` or F-curves; Action API differences are in ``action_api``.

Frames: world metres, +z up. Per bone b, with ``A_b`` its rest matrix in armature space
(``bone.matrix_local``, rotation part ``Ar_b``), ``h_b`` its rest head, ``W`` the object's
world matrix (rotation ``R_W``, uniform scale ``s``, translation ``t``) and a joint's world
rotation ``G_j`` and position ``p_j`` from ``ldp_core.kinematics``:

* the pose matrix in armature space is ``P_b = [R_W^T G_j Ar_b, W^-1 p_j]``;
* the bone's basis rotation is ``Ar_b^T R_j Ar_b`` (``R_j`` the joint's local rotation;
  for the root, in armature axes), and the root's basis location ``Ar_0^T (W^-1 p_0 − h_0)``.

Blender then reproduces ``p_j`` exactly for rigs whose rest offsets are the Motion's, which
holds for rigs made by ``rig.py`` and by Blender's BVH importer.
"""

from __future__ import annotations

from contextlib import contextmanager

import bpy
import numpy as np

from ldp_core.bvh import Motion
from ldp_core.errors import SceneError, SkeletonMismatchError
from ldp_core.skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS

from . import action_api
from .quaternions import make_continuous, matrix_to_quaternion

STASH_TRACK = "LDP previous action"
#: Net generalized IPM force components (``Prediction.net_force``: in the character's own
#: frame, x forward), keyed as custom properties on the armature object.
FORCE_PROPS = (
    ("ldp_force_x", "Net force on the pendulum's cart along the character's forward axis, N"),
    ("ldp_force_y", "Net force on the pendulum's cart towards the character's left, N"),
    ("ldp_torque_theta", "Net torque on the forward lean angle theta, N·m"),
    ("ldp_torque_phi", "Net torque on the sideways lean angle phi, N·m"),
)
_FORCE_GROUP = "LDP net force"
_PARENTS = np.array([max(p, 0) for p in PARENTS])
_BONE_FIELDS = ("location", "rotation_quaternion", "rotation_euler", "rotation_axis_angle", "scale")
_LINEAR = 1  # index of 'LINEAR' in Keyframe.interpolation's enum


def check_hierarchy(obj) -> None:
    """Raise ``SkeletonMismatchError`` unless ``obj`` is an armature with the FZJ bones."""
    if obj is None or obj.type != "ARMATURE":
        found = "nothing" if obj is None else f"a {obj.type.lower()} object"
        raise SkeletonMismatchError(f"expected an armature, found {found}")
    bones = obj.data.bones
    names = sorted(b.name for b in bones)
    if len(bones) != NUM_JOINTS or set(names) != set(JOINT_NAMES):
        raise SkeletonMismatchError(
            f"armature '{obj.name}' is not the 22-joint FZJ skeleton: expected bones joint_0 … "
            f"joint_21, found {len(bones)} bones ({', '.join(names[:6])}"
            f"{', …' if len(names) > 6 else ''})"
        )
    for j, name in enumerate(JOINT_NAMES):
        bone = bones[name]
        parent = bone.parent.name if bone.parent else None
        expected = JOINT_NAMES[PARENTS[j]] if PARENTS[j] >= 0 else None
        if parent != expected:
            raise SkeletonMismatchError(
                f"armature '{obj.name}': bone {name} should have parent {expected}, found {parent}"
            )
        if not bone.use_inherit_rotation or not bone.use_local_location:
            raise SkeletonMismatchError(
                f"armature '{obj.name}': bone {name} must inherit rotation and use local location"
            )


def _world(obj) -> tuple[np.ndarray, float, np.ndarray]:
    """Object matrix as rotation ``(3, 3)``, uniform scale, translation ``(3,)``."""
    mat = np.array(obj.matrix_world, dtype=np.float64)
    lin = mat[:3, :3]
    scales = np.linalg.norm(lin, axis=0)
    if np.ptp(scales) > 1e-6 * scales.max() or np.linalg.det(lin) <= 0:
        raise SceneError(
            f"character '{obj.name}': its object scale must be uniform and positive, "
            f"found {np.round(scales, 6).tolist()} (apply the scale)"
        )
    return lin / scales, float(scales[0]), mat[:3, 3]


def _rest(obj) -> tuple[np.ndarray, np.ndarray]:
    """Rest heads ``(22, 3)`` and rest rotations ``(22, 3, 3)`` in armature space."""
    bones = [obj.data.bones[name] for name in JOINT_NAMES]
    mats = np.array([np.array(b.matrix_local) for b in bones])
    rot = mats[:, :3, :3] / np.linalg.norm(mats[:, :3, :3], axis=1, keepdims=True)
    return mats[:, :3, 3].copy(), rot


def _offsets(obj) -> np.ndarray:
    """Bone offsets ``(22, 3)`` in world metres (root: zero), from the rest pose."""
    heads, _ = _rest(obj)
    offsets = _world(obj)[1] * (heads - heads[_PARENTS])
    offsets[0] = 0.0
    return offsets


def read_pose(obj, frame_time: float) -> Motion:
    """The evaluated pose of ``obj`` now as a one-frame world ``Motion``.

    Raises ``SkeletonMismatchError`` for another hierarchy and ``SceneError`` when bones
    are translated or scaled in the pose (LDP keeps the rig's bone lengths).
    """
    check_hierarchy(obj)
    r_w, scale, shift = _world(obj)
    _, rest_rot = _rest(obj)
    pose = np.array([np.array(obj.pose.bones[n].matrix) for n in JOINT_NAMES])
    pose_rot = pose[:, :3, :3] / np.linalg.norm(pose[:, :3, :3], axis=1, keepdims=True)
    glob = r_w @ pose_rot @ np.swapaxes(rest_rot, 1, 2)
    pos = scale * pose[:, :3, 3] @ r_w.T + shift
    local = np.swapaxes(glob[_PARENTS], 1, 2) @ glob
    local[0] = glob[0]
    offsets = _offsets(obj)
    bones = pos[1:] - pos[_PARENTS[1:]]
    expected = (glob[_PARENTS[1:]] @ offsets[1:, :, None])[..., 0]
    bad = np.flatnonzero(np.linalg.norm(bones - expected, axis=1) > 1e-5)
    if bad.size:
        raise SceneError(
            f"character '{obj.name}': bone {JOINT_NAMES[bad[0] + 1]} is moved or scaled away "
            f"from its rest offset in the pose; LDP needs the rig's own bone lengths"
        )
    return Motion(offsets, pos[None, 0], local[None], frame_time)


@contextmanager
def pre_bake_state(objs):
    """Temporarily show baked characters as they were before their bake (for reading
    their pose); everything is put back on exit."""
    swapped = []
    try:
        for obj in objs:
            if obj.ldp.baked:
                saved = (obj.animation_data.action, action_api.slot_identifier(obj))
                swapped.append((obj, saved, _bone_values(obj)))
                action_api.assign(obj, obj.ldp.previous_action, obj.ldp.previous_slot)
                _restore_saved_bones(obj)
        yield
    finally:
        for obj, (action, slot), values in reversed(swapped):
            _set_bone_values(obj, values)
            action_api.assign(obj, action, slot)


def basis_keys(obj, motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """Pose-bone values that make ``obj`` follow the world ``motion``.

    Returns the root's basis location ``(T, 3)`` and every bone's basis quaternion
    ``(T, 22, 4)`` (w, x, y, z), continuous in time.
    """
    offsets = _offsets(obj)
    if not np.allclose(motion.offsets[1:], offsets[1:], atol=1e-6):
        worst = np.abs(motion.offsets - offsets).max()
        raise SkeletonMismatchError(
            f"character '{obj.name}': predicted bone offsets differ from the rig's by {worst:.2e} m"
        )
    r_w, scale, shift = _world(obj)
    heads, rest_rot = _rest(obj)
    local = np.array(motion.rotations)
    local[:, 0] = r_w.T @ local[:, 0]
    basis = np.swapaxes(rest_rot, 1, 2)[None] @ local @ rest_rot[None]
    root_arm = (motion.root_positions + motion.offsets[0] - shift) @ r_w / scale
    root_loc = (root_arm - heads[0]) @ rest_rot[0]
    return root_loc, make_continuous(matrix_to_quaternion(basis))


def apply_pose(obj, motion: Motion) -> None:
    """Set the static pose of ``obj`` (no keys) to frame 0 of the world ``motion``."""
    root_loc, quats = basis_keys(obj, motion)
    for j, name in enumerate(JOINT_NAMES):
        bone = obj.pose.bones[name]
        bone.rotation_mode = "QUATERNION"
        bone.rotation_quaternion = quats[0, j]
        bone.location = root_loc[0] if j == 0 else (0.0, 0.0, 0.0)


def _bone_values(obj) -> dict:
    return {
        b.name: (b.rotation_mode, *(tuple(getattr(b, f)) for f in _BONE_FIELDS))
        for b in obj.pose.bones
    }


def _set_bone_values(obj, values: dict) -> None:
    for bone in obj.pose.bones:
        mode, *fields = values[bone.name]
        bone.rotation_mode = mode
        for field, value in zip(_BONE_FIELDS, fields, strict=True):
            setattr(bone, field, value)


def _save_bones(obj) -> None:
    saved = obj.ldp.saved_bones
    saved.clear()
    for name, (mode, *fields) in _bone_values(obj).items():
        item = saved.add()
        item.name = name
        item.rotation_mode = mode
        for field, value in zip(_BONE_FIELDS, fields, strict=True):
            setattr(item, field, value)


def _restore_saved_bones(obj) -> None:
    values = {
        item.name: (item.rotation_mode, *(tuple(getattr(item, f)) for f in _BONE_FIELDS))
        for item in obj.ldp.saved_bones
    }
    _set_bone_values(obj, values)


def _key(curves, data_path: str, index: int, group: str, frames, values) -> None:
    fcurve = curves.new(data_path, index, group)
    points = fcurve.keyframe_points
    points.add(len(frames))
    points.foreach_set("co", np.column_stack([frames, values]).astype(np.float32).ravel())
    points.foreach_set("interpolation", np.full(len(frames), _LINEAR, dtype=np.int32))
    fcurve.update()


def write_bake(obj, motion: Motion, net_force: np.ndarray, frame_start: int) -> None:
    """Bake ``motion`` (world, one frame per Blender frame from ``frame_start``) and the
    net force ``(T, 4)`` [F_x N, F_y N, τ_θ N·m, τ_φ N·m] into a new action on ``obj``.

    A previous LDP bake is cleared first; the action it had before is stashed on a muted
    NLA track and kept in ``obj.ldp`` so that ``clear_bake`` restores it.
    """
    root_loc, quats = basis_keys(obj, motion)
    if obj.ldp.baked:
        clear_bake(obj)
    settings = obj.ldp
    settings.had_animation_data = obj.animation_data is not None
    previous = obj.animation_data.action if obj.animation_data else None
    settings.previous_action = previous
    settings.previous_slot = action_api.slot_identifier(obj)
    _save_bones(obj)
    if previous is not None:
        action_api.stash(obj, previous, settings.previous_slot, STASH_TRACK)
    action = action_api.new_action(obj, f"{obj.name}.LDP")
    curves = action_api.CurveSet(obj, action)
    frames = frame_start + np.arange(motion.num_frames, dtype=np.float64)
    for j, name in enumerate(JOINT_NAMES):
        bone = obj.pose.bones[name]
        bone.rotation_mode = "QUATERNION"
        bone.location = (0.0, 0.0, 0.0)
        bone.scale = (1.0, 1.0, 1.0)
        path = bone.path_from_id("rotation_quaternion")
        for i in range(4):
            _key(curves, path, i, name, frames, quats[:, j, i])
        if j == 0:
            for i in range(3):
                _key(curves, bone.path_from_id("location"), i, name, frames, root_loc[:, i])
    for k, (prop, description) in enumerate(FORCE_PROPS):
        obj[prop] = float(net_force[0, k])
        obj.id_properties_ui(prop).update(description=description)
        _key(curves, f'["{prop}"]', 0, _FORCE_GROUP, frames, net_force[:, k])
    settings.baked_action = action
    settings.baked = True


def clear_bake(obj) -> None:
    """Undo ``write_bake`` on ``obj``: the previous action, bone values and modes come back,
    the baked action, its NLA stash and the force properties are removed."""
    settings = obj.ldp
    if not settings.baked:
        return
    baked = settings.baked_action
    action_api.unstash(obj, STASH_TRACK)
    action_api.assign(obj, settings.previous_action, settings.previous_slot)
    _restore_saved_bones(obj)
    for prop, _ in FORCE_PROPS:
        if prop in obj:
            del obj[prop]
    settings.baked_action = None
    settings.previous_action = None
    settings.previous_slot = ""
    settings.saved_bones.clear()
    settings.baked = False
    if baked is not None:
        bpy.data.actions.remove(baked)
    if not settings.had_animation_data:
        obj.animation_data_clear()
    settings.had_animation_data = False


def hip_position(obj) -> np.ndarray:
    """World position ``(3,)`` m of the root joint (joint_0) in the evaluated pose now."""
    return np.array(obj.matrix_world @ obj.pose.bones[JOINT_NAMES[0]].head)
