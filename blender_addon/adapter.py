"""The one adapter between Blender armatures and ``ldp_core`` arrays.

Any humanoid rig with a bone map (``bone_maps``: the add-on's own ``joint_0 … joint_21``,
Mixamo, UE5, SMPL, or a map stored on the object) is read into a one-frame world
``ldp_core.bvh.Motion`` at the bake's first frame (``read_rig``: its evaluated pose there,
so its own animation), and a predicted Motion is written back as keyframes of the mapped
bones (``write_bake``). No other add-on module touches ``pose.bones`` or F-curves; Action
API differences are in ``action_api``; the rotation math is in ``retarget`` (numpy only).

Frames: world metres, +z up. Per bone, ``rest_b`` is its rest matrix in armature space
(``bone.matrix_local``), ``W`` the object's world matrix (rotation ``R_W``, uniform scale
``s``, translation ``t``; parents and FBX's 0.01 included). A mapped bone of world rotation
``Q`` (``retarget.target_rotations``) gets the basis rotation ``(Rot(M_parent) · rest_pᵀ ·
rest_b)ᵀ · R_Wᵀ Q``, with ``M_parent`` the parent's pose matrix computed here by forward
kinematics: bones between two mapped bones (UE5's spine_02) keep their basis of the first
frame, bones above the mapped hip keep their evaluated matrix of the first frame. The hip
also gets the basis location that puts its head on the predicted hip.

The bake is non-destructive: the user's action goes, unchanged, onto an NLA track
``LDP animation`` (holding outside its range), the reaction is a new action on the track
``LDP reaction`` above it, from the bake's first frame on, blending in over
``blend_in`` frames (its influence is keyed); ``clear_bake`` puts everything back.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import bpy
import numpy as np

from ldp_core.bvh import Motion
from ldp_core.errors import SceneError, SkeletonMismatchError
from ldp_core.kinematics import motion_positions
from ldp_core.skeleton import NUM_JOINTS, PARENTS

from . import action_api, bone_maps, retarget

USER_TRACK = "LDP animation"
REACTION_TRACK = "LDP reaction"
#: Net generalized IPM force components (``Prediction.net_force``: in the character's own
#: frame, x forward), keyed as custom properties on the armature object.
FORCE_PROPS = (
    ("ldp_force_x", "Net force on the pendulum's cart along the character's forward axis, N"),
    ("ldp_force_y", "Net force on the pendulum's cart towards the character's left, N"),
    ("ldp_torque_theta", "Net torque on the forward lean angle theta, N·m"),
    ("ldp_torque_phi", "Net torque on the sideways lean angle phi, N·m"),
)
_FORCE_GROUP = "LDP net force"
_BONE_FIELDS = ("location", "rotation_quaternion", "rotation_euler", "rotation_axis_angle", "scale")
_LINEAR = 1  # index of 'LINEAR' in Keyframe.interpolation's enum
_EULER = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


@dataclass
class Rig:
    """What writing the bake needs from a character, read at the bake's first frame.

    bones: the mapped bone of each joint (22); chain: unmapped bones between two mapped
    ones, parents first, with their basis rotation ``(3, 3)``; align: ``(22, 3, 3)``
    (``retarget.alignment``); world: ``R_W (3, 3)``, ``s``, ``t (3,)``; hip_base: ``(4, 4)``
    armature-space matrix the hip's basis is applied to.
    """

    obj: object
    map_name: str
    bones: tuple[str, ...]
    chain: dict
    align: np.ndarray
    world: tuple
    hip_base: np.ndarray


def _stored_map(obj) -> dict[str, str]:
    return {entry.name: entry.bone for entry in obj.ldp.bone_map if entry.bone}


def bone_map(obj) -> tuple[str, tuple[str, ...]]:
    """(map name, 22 bone names) of ``obj``: its stored map if it has one, else the preset
    detected from its bone names. Raises ``BoneMapError`` listing the missing joints."""
    if obj is None or obj.type != "ARMATURE":
        found = "nothing" if obj is None else f"a {obj.type.lower()} object"
        raise SkeletonMismatchError(f"expected an armature, found {found}")
    names = [b.name for b in obj.data.bones]
    stored = _stored_map(obj)
    if stored:
        custom = bone_maps.BoneMap(
            obj.ldp.bone_map_name or "custom",
            tuple(stored.get(k, "") for k in bone_maps.JOINT_KEYS),
        )
        bones, missing = bone_maps.resolve(custom, names)
        if missing:
            raise bone_maps.BoneMapError(
                f"armature '{obj.name}': its bone map lacks {len(missing)} of 22 joints "
                f"({', '.join(missing)}): pick a bone for each in the LDP panel (Bone Map)"
            )
        return custom.name, bones
    try:
        return bone_maps.detect(names)
    except bone_maps.BoneMapError as exc:
        raise bone_maps.BoneMapError(f"armature '{obj.name}': {exc}") from None


def store_map(obj, name: str, bones) -> None:
    """Store a map (22 bone names, ``""`` = none) on ``obj`` (``obj.ldp.bone_map``)."""
    entries = obj.ldp.bone_map
    entries.clear()
    for key, bone in zip(bone_maps.JOINT_KEYS, bones, strict=True):
        item = entries.add()
        item.name, item.bone = key, bone
    obj.ldp.bone_map_name = name


def _chain(obj, bones: tuple[str, ...]) -> list[str]:
    """Unmapped bones between mapped ones, parents first; checks the hierarchy."""
    data = obj.data.bones
    chain: list[str] = []
    for j in range(1, NUM_JOINTS):
        parent_bone = bones[PARENTS[j]]
        between = []
        bone = data[bones[j]].parent
        while bone is not None and bone.name != parent_bone:
            between.append(bone.name)
            bone = bone.parent
        if bone is None:
            key, parent_key = bone_maps.JOINT_KEYS[j], bone_maps.JOINT_KEYS[PARENTS[j]]
            raise SkeletonMismatchError(
                f"armature '{obj.name}': bone '{bones[j]}' ({key}) is not below "
                f"'{parent_bone}' ({parent_key}); fix the bone map"
            )
        chain.extend(b for b in reversed(between) if b not in chain)
    for name in (*bones, *chain):
        if not data[name].use_inherit_rotation:
            raise SkeletonMismatchError(
                f"armature '{obj.name}': bone '{name}' must inherit rotation (Bone properties → "
                "Relations → Inherit Rotation)"
            )
    return chain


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


def _rot(mats: np.ndarray) -> np.ndarray:
    """Rotation parts of matrices ``(..., 4, 4)`` or ``(..., 3, 3)`` (columns normalised)."""
    lin = mats[..., :3, :3]
    return lin / np.linalg.norm(lin, axis=-2, keepdims=True)


def _reference_offsets(obj, map_name: str, bones) -> np.ndarray:
    """FZJ offsets whose zero-rotation pose is the FZJ rest: the rig's own rest offsets for
    rigs with the FZJ bones (turned to face +x, z up: ``retarget.own_reference``; the add-on's
    own rigs are then not retargeted at all), else the built-in body's."""
    if map_name == bone_maps.OWN_PRESET:
        heads = np.array([obj.data.bones[b].head_local for b in bones])
        return retarget.own_reference(heads - heads[[max(p, 0) for p in PARENTS]])
    from ldp_core.scene import default_pose

    return default_pose().offsets


def read_rig(obj, frame_time: float) -> tuple[Motion, Rig]:
    """The evaluated pose of ``obj`` now as a one-frame world ``Motion`` (on the rig's own
    proportions), and what ``write_bake`` needs to follow a prediction."""
    map_name, bones = bone_map(obj)
    chain = _chain(obj, bones)
    r_w, scale, shift = _world(obj)
    rest = np.array([np.array(obj.data.bones[b].matrix_local) for b in bones])
    pose = np.array([np.array(obj.pose.bones[b].matrix) for b in bones])
    rest_heads = scale * rest[:, :3, 3] @ r_w.T + shift
    pose_heads = scale * pose[:, :3, 3] @ r_w.T + shift
    try:
        align = retarget.alignment(
            rest_heads, r_w @ _rot(rest), _reference_offsets(obj, map_name, bones)
        )
    except ValueError as exc:
        raise SkeletonMismatchError(f"armature '{obj.name}': {exc}") from None
    motion = retarget.source_motion(pose_heads, r_w @ _rot(pose), align, frame_time)
    held = {b: _rot(np.array(obj.pose.bones[b].matrix_basis)) for b in chain}
    hip = obj.data.bones[bones[0]]
    if hip.parent is None:
        base = rest[0]
    else:
        parent_pose = np.array(obj.pose.bones[hip.parent.name].matrix)
        base = parent_pose @ np.linalg.inv(np.array(hip.parent.matrix_local)) @ rest[0]
    return motion, Rig(obj, map_name, bones, held, align, (r_w, scale, shift), base)


def read_pose(obj, frame_time: float) -> Motion:
    """The evaluated pose of ``obj`` now as a one-frame world ``Motion``."""
    return read_rig(obj, frame_time)[0]


def basis_keys(rig: Rig, motion: Motion) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Pose-bone values that make the rig follow the world ``motion``: the hip's basis
    location ``(T, 3)`` and the basis rotation ``(T, 3, 3)`` of every mapped and chain bone."""
    obj, bones = rig.obj, rig.bones
    r_w, scale, shift = rig.world
    arm = r_w.T @ retarget.target_rotations(motion, rig.align)  # (T, 22, 3, 3)
    by_bone = {b: j for j, b in enumerate(bones)}
    data = obj.data.bones
    rest_rot = {b: _rot(np.array(data[b].matrix_local)) for b in (*bones, *rig.chain)}
    pose_rot: dict[str, np.ndarray] = {}
    basis: dict[str, np.ndarray] = {}
    base_rot = _rot(rig.hip_base)
    basis[bones[0]] = base_rot.T @ arm[:, 0]
    pose_rot[bones[0]] = arm[:, 0]
    order = sorted((*bones[1:], *rig.chain), key=lambda b: _depth(data[b]))
    for name in order:
        parent = data[name].parent.name
        base = pose_rot[parent] @ (rest_rot[parent].T @ rest_rot[name])
        if name in by_bone:
            basis[name] = np.swapaxes(base, -1, -2) @ arm[:, by_bone[name]]
            pose_rot[name] = arm[:, by_bone[name]]
        else:
            basis[name] = np.broadcast_to(rig.chain[name], base.shape).copy()
            pose_rot[name] = base @ rig.chain[name]
    hips = motion_positions(motion)[:, 0]
    head_arm = (hips - shift) @ r_w / scale
    lin = rig.hip_base[:3, :3]
    location = (head_arm - rig.hip_base[:3, 3]) @ np.linalg.inv(lin).T
    return location, basis


def _depth(bone) -> int:
    depth = 0
    while bone.parent is not None:
        bone, depth = bone.parent, depth + 1
    return depth


@contextmanager
def pre_bake_state(objs):
    """Temporarily show baked characters as they were before their bake (for reading
    their pose); everything is put back on exit."""
    swapped = []
    try:
        for obj in objs:
            if obj.ldp.baked:
                track = obj.animation_data.nla_tracks.get(REACTION_TRACK)
                swapped.append((obj, track, _bone_values(obj)))
                if track is not None:
                    track.mute = True
                _restore_saved_bones(obj)
        yield
    finally:
        for obj, track, values in reversed(swapped):
            if track is not None:
                track.mute = False
            _set_bone_values(obj, values)


def apply_pose(obj, motion: Motion) -> None:
    """Set the static pose of ``obj`` (no keys) to frame 0 of the world ``motion``."""
    rest_motion, rig = read_rig(obj, motion.frame_time)
    location, basis = basis_keys(rig, motion)
    for name, rot in basis.items():
        bone = obj.pose.bones[name]
        bone.rotation_mode = "QUATERNION"
        bone.rotation_quaternion = retarget.quaternions(rot[:1])[0]
    obj.pose.bones[rig.bones[0]].location = location[0]


def _bone_values(obj) -> dict:
    return {
        b.name: (b.rotation_mode, *(tuple(getattr(b, f)) for f in _BONE_FIELDS))
        for b in obj.pose.bones
    }


def _set_bone_values(obj, values: dict) -> None:
    for bone in obj.pose.bones:
        if bone.name not in values:
            continue
        mode, *fields = values[bone.name]
        bone.rotation_mode = mode
        for field, value in zip(_BONE_FIELDS, fields, strict=True):
            setattr(bone, field, value)


def _save_bones(obj, names) -> None:
    saved = obj.ldp.saved_bones
    saved.clear()
    values = _bone_values(obj)
    for name in names:
        mode, *fields = values[name]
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


def _rotation_channels(bone, rot: np.ndarray) -> tuple[str, np.ndarray]:
    """(property, values ``(T, n)``) of rotations ``(T, 3, 3)`` in the bone's rotation mode
    (axis-angle bones are switched to quaternions; ``clear_bake`` restores the mode)."""
    if bone.rotation_mode in _EULER:
        return "rotation_euler", retarget.matrix_to_euler(rot, bone.rotation_mode)
    bone.rotation_mode = "QUATERNION"
    return "rotation_quaternion", retarget.quaternions(rot)


def write_bake(
    rig: Rig, motion: Motion, net_force: np.ndarray, frame_start: int, blend_in: int = 0
) -> None:
    """Bake ``motion`` (world, one frame per Blender frame from ``frame_start``) and the
    net force ``(T, 4)`` [F_x N, F_y N, τ_θ N·m, τ_φ N·m] into a reaction action on an NLA
    track of ``rig.obj``, blending in over ``blend_in`` frames from the user's animation.

    A previous LDP bake is cleared first; what was there is kept in ``obj.ldp`` so that
    ``clear_bake`` restores it.
    """
    obj = rig.obj
    location, basis = basis_keys(rig, motion)
    if obj.ldp.baked:
        clear_bake(obj)
    settings = obj.ldp
    settings.had_animation_data = obj.animation_data is not None
    user = obj.animation_data.action if obj.animation_data else None
    settings.previous_action = user
    settings.previous_slot = action_api.slot_identifier(obj)
    _save_bones(obj, basis)
    frames = frame_start + np.arange(motion.num_frames, dtype=np.float64)
    action = action_api.new_action(obj, f"{obj.name}.LDP")
    slot = action_api.slot_identifier(obj)
    curves = action_api.CurveSet(obj, action)
    for name, rot in basis.items():
        bone = obj.pose.bones[name]
        prop, values = _rotation_channels(bone, rot)
        path = bone.path_from_id(prop)
        for i in range(values.shape[1]):
            _key(curves, path, i, name, frames, values[:, i])
    hip = obj.pose.bones[rig.bones[0]]
    for i in range(3):
        _key(curves, hip.path_from_id("location"), i, hip.name, frames, location[:, i])
    for k, (prop, description) in enumerate(FORCE_PROPS):
        obj[prop] = float(net_force[0, k])
        obj.id_properties_ui(prop).update(description=description)
        _key(curves, f'["{prop}"]', 0, _FORCE_GROUP, frames, net_force[:, k])
    action_api.assign(obj, None)
    scene = bpy.context.scene
    if user is not None:
        span = (min(scene.frame_start, frame_start), max(scene.frame_end, frames[-1]))
        action_api.add_strip(obj, USER_TRACK, user, settings.previous_slot, span)
    span, fade = (frames[0], frames[-1]), None
    if user is not None:  # the reaction strip starts early, at influence 0 until the push
        span = (min(scene.frame_start, frame_start), frames[-1])
        fade = (frame_start, frame_start + max(int(blend_in), 0))
    action_api.add_strip(obj, REACTION_TRACK, action, slot, span, fade)
    settings.baked_action = action
    settings.baked = True


def clear_bake(obj) -> None:
    """Undo ``write_bake`` on ``obj``: the user's action (unchanged), bone values and modes
    come back; the reaction action, the NLA tracks and the force properties are removed."""
    settings = obj.ldp
    if not settings.baked:
        return
    baked = settings.baked_action
    action_api.remove_track(obj, REACTION_TRACK)
    action_api.remove_track(obj, USER_TRACK)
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
    """World position ``(3,)`` m of the mapped hip bone in the evaluated pose now."""
    stored = _stored_map(obj)
    name = stored.get("hips") or bone_map(obj)[1][0]
    return np.array(obj.matrix_world @ obj.pose.bones[name].head)


def head_height(motion: Motion) -> float:
    """Height m of the head joint above the lowest foot joint in the first frame."""
    pos = motion_positions(motion)[0]
    return float(pos[5, 2] - pos[[16, 17, 20, 21], 2].min())
