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

A rig with fewer spine bones than the three LDP spine joints leaves the others unmapped: an
unmapped spine joint is read at its place between the mapped joints below and above it
(``retarget.spine_fill``, at the FZJ rest proportions), turning with the bone below it, so
the core gets all 22 joints. That bone stands for every segment up to the next mapped joint:
it is keyed with the predicted rotation of the topmost of those segments (its twist: the one
the neck and the clavicles hang from), swung so that its chord from its head to the next
mapped joint's head points where the predicted joints' chord points (``Rig.spans``). The
hip, which the legs hang from, keeps the hip joint's rotation when spine_1 is unmapped.

The bake is non-destructive: the user's action goes, unchanged, onto an NLA track
``LDP animation`` (holding outside its range), the reaction is a new action on the track
``LDP reaction`` above it, from the bake's first frame on, blending in over ``blend_in``
frames (its influence is keyed) from the frame the character starts to move (a character
that never moves keeps playing its own animation: the track is muted); with Blend Back a
third track ``LDP back to animation`` hands back to the user's animation once the
character is at rest (``add_blend_back``); ``clear_bake`` puts everything back.

Rigs whose joints follow their controls through constraints (a map with ``controls``:
Rigify) are read the same way, but keyed on the controls: ``solving_controls`` lets Blender
evaluate the rig frame by frame to find the control values (a generator, so that the bake
can show its progress and stop it), with the map's switches (IK/FK) keyed for the bake.
Characters outside the model's statures are scaled in ``bake``.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import bpy
import numpy as np

from ldp_core.bvh import Motion
from ldp_core.errors import SceneError, SkeletonMismatchError
from ldp_core.kinematics import global_rotations, motion_positions
from ldp_core.skeleton import NUM_JOINTS, PARENTS

from . import action_api, bone_maps, retarget

USER_TRACK = "LDP animation"
REACTION_TRACK = "LDP reaction"
#: Blend Back: the user's animation again once the character is at rest, displaced to
#: where the reaction left it (``add_blend_back``).
OFFSET_TRACK = "LDP back to animation"
#: Files baked before the NLA tracks: the baked action was active, the user's action
#: stashed on this muted track; ``pre_bake_state`` and ``clear_bake`` still handle them.
LEGACY_STASH_TRACK = "LDP previous action"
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
    #: Each keyed bone's rotation values at the first frame as the user's animation had them
    #: (its mode's property), so the reaction's keys start on the same side (q, not −q; Euler
    #: angles within π) and the blend-in does not take the long way round.
    start_values: dict = None
    #: A rig keyed through its controls (a map with ``controls``, e.g. Rigify), else None.
    controls: Controls | None = None
    #: Spine bones that stand for several LDP segments (a rig with fewer spine bones): bone
    #: → (its joint k, the topmost unmapped joint m above it, the next mapped joint u,
    #: the chord from its head to u's head in the bone's own axes at the first frame ``(3,)``).
    spans: dict = None

    @property
    def root(self) -> str:
        """The bone whose location keys carry the hip."""
        return self.controls.root if self.controls else self.bones[0]


@dataclass
class Controls:
    """What keying a rig through its controls needs (``bone_maps`` maps with ``controls``).

    names: the control of each joint (22); root: the control whose location moves the hip;
    align: ``(22, 3, 3)`` ``G_jᵀ · C_j`` with ``C_j`` the control's world rest rotation (the
    control turns rigidly with its joint's bone when the rig is in FK); pose: every pose
    bone's values at the bake's first frame (``_bone_values``); hold: controls keyed with
    those values; switches: (bone, property, value, label) keyed over the bake.
    """

    names: tuple[str, ...]
    root: str
    align: np.ndarray
    pose: dict
    hold: tuple[str, ...]
    switches: tuple
    #: The control Blend Back moves to keep the displacement (Rigify's root: it carries the
    #: IK targets too).
    offset: str = ""


#: Passes of the control solve per frame at most, and when it stops: every control within
#: ``_SOLVE_RAD`` of its target rotation and the hip within ``_SOLVE_M`` of its target.
_SOLVE_PASSES = 24
_SOLVE_RAD = 3e-3
_SOLVE_M = 2e-5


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
        needed = bone_maps.required(missing)
        if needed:
            raise bone_maps.BoneMapError(
                f"armature '{obj.name}': its bone map lacks {bone_maps.lacking(needed)}; "
                "pick the bones in the LDP panel (Bone Map)"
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
    keys = bone_maps.JOINT_KEYS
    for j, name in enumerate(bones):
        first = bones.index(name) if name else j
        if first != j:
            raise SkeletonMismatchError(
                f"armature '{obj.name}': bone '{name}' is mapped to two joints ({keys[first]} "
                f"and {keys[j]}); map each bone to one joint (a rig with fewer spine bones "
                "leaves the spine joints it lacks empty: they are placed between the mapped "
                "ones)"
            )
    chain: list[str] = []
    for j in range(1, NUM_JOINTS):
        if not bones[j]:  # an absent leaf or spine joint: nothing to check
            continue
        parent_bone = bones[bone_maps.mapped_parent(bones, j)]
        between = []
        bone = data[bones[j]].parent
        while bone is not None and bone.name != parent_bone:
            between.append(bone.name)
            bone = bone.parent
        if bone is None:
            key, parent_key = keys[j], keys[bone_maps.mapped_parent(bones, j)]
            raise SkeletonMismatchError(
                f"armature '{obj.name}': bone '{bones[j]}' ({key}) is not below "
                f"'{parent_bone}' ({parent_key}); fix the bone map"
            )
        chain.extend(b for b in reversed(between) if b not in chain)
    hip = data[bones[0]]
    if hip.use_connect or not hip.use_local_location:
        raise SkeletonMismatchError(
            f"armature '{obj.name}': the hip bone '{hip.name}' carries the root motion, so it "
            "must not be connected to its parent and must use local location (Bone "
            "properties → Relations)"
        )
    for name in (*filter(None, bones), *chain):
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
    if map_name == bone_maps.OWN_PRESET and all(bones):
        heads = np.array([obj.data.bones[b].head_local for b in bones])
        return retarget.own_reference(heads - heads[[max(p, 0) for p in PARENTS]])
    from ldp_core.scene import default_pose

    return default_pose().offsets


def read_rig(obj, frame_time: float) -> tuple[Motion, Rig]:
    """The evaluated pose of ``obj`` now as a one-frame world ``Motion`` (on the rig's own
    proportions), and what ``write_bake`` needs to follow a prediction."""
    map_name, bones = bone_map(obj)
    spec = bone_maps.with_controls(map_name)
    fill = retarget.spine_fill([bool(b) for b in bones])
    if spec is not None and fill:
        raise SkeletonMismatchError(
            f"armature '{obj.name}': the '{map_name}' bone map keys controls, which needs a "
            f"bone for every spine joint ({', '.join(bone_maps.JOINT_KEYS[v] for v in fill)} "
            "are empty)"
        )
    chain = _chain(obj, bones) if spec is None else _check_controls(obj, map_name, spec)
    r_w, scale, shift = _world(obj)
    rest, pose, rest_at, pose_at = [], [], [], []
    data, posed = obj.data.bones, obj.pose.bones
    for j, name in enumerate(bones):
        # An absent leaf joint sits at its parent bone's tail and turns with that bone; an
        # absent spine joint turns with the bone below it (placed by ``fill_spine`` below).
        bone = name or bones[fill[j][0] if j in fill else PARENTS[j]]
        rest.append(np.array(data[bone].matrix_local))
        pose.append(np.array(posed[bone].matrix))
        rest_at.append(data[bone].head_local if name or j in fill else data[bone].tail_local)
        pose_at.append(posed[bone].head if name or j in fill else posed[bone].tail)
    rest, pose = np.array(rest), np.array(pose)
    rest_at = retarget.fill_spine(np.array(rest_at), fill)
    pose_at = retarget.fill_spine(np.array(pose_at), fill)
    rest_heads = scale * rest_at @ r_w.T + shift
    pose_heads = scale * pose_at @ r_w.T + shift
    spans = {}
    for v, (a, u, _) in sorted(fill.items()):
        if a > 0:  # a spine bone standing for the segments a → … → u (the hip keeps its own)
            chord = _rot(pose[a]).T @ (pose_at[u] - pose_at[a])
            spans[bones[a]] = (a, max(v, spans.get(bones[a], (0, 0))[1]), u, chord)
    try:
        frames = retarget.rest_frames(rest_heads, _reference_offsets(obj, map_name, bones))
    except ValueError as exc:
        raise SkeletonMismatchError(f"armature '{obj.name}': {exc}") from None
    align = np.swapaxes(frames, -1, -2) @ (r_w @ _rot(rest))
    motion = retarget.source_motion(pose_heads, r_w @ _rot(pose), align, frame_time)
    controls = None
    if spec is not None:
        control_rest = np.array([np.array(data[c].matrix_local) for c in spec.controls])
        controls = Controls(
            spec.controls,
            spec.root_control,
            np.swapaxes(frames, -1, -2) @ (r_w @ _rot(control_rest)),
            _bone_values(obj),
            spec.hold,
            spec.switches,
            spec.offset_control or spec.root_control,
        )
    held = {b: _rot(np.array(obj.pose.bones[b].matrix_basis)) for b in chain}
    hip = obj.data.bones[bones[0]]
    if hip.parent is None:
        base = rest[0]
    else:
        parent_pose = np.array(obj.pose.bones[hip.parent.name].matrix)
        base = parent_pose @ np.linalg.inv(np.array(hip.parent.matrix_local)) @ rest[0]
    start = {}
    keyed = (*filter(None, bones), *chain) if spec is None else _control_bones(controls)
    for name in keyed:
        bone = obj.pose.bones[name]
        if bone.rotation_mode in _EULER:
            start[name] = np.array(bone.rotation_euler)
        elif bone.rotation_mode == "QUATERNION":
            start[name] = np.array(bone.rotation_quaternion)
    rig = Rig(obj, map_name, bones, held, align, (r_w, scale, shift), base, start, controls,
              spans)  # fmt: skip
    return motion, rig


def _control_bones(controls: Controls) -> tuple[str, ...]:
    return (*controls.names, controls.root, *controls.hold)


def _check_controls(obj, map_name: str, spec) -> list:
    """Checks that the rig has the map's controls and switches (none of the controls may
    have constraints of its own); returns the (empty) chain."""
    posed = obj.pose.bones
    wanted = (*spec.controls, spec.root_control, *spec.hold, *(s[0] for s in spec.switches),
              *filter(None, [spec.offset_control]))  # fmt: skip
    missing = sorted({n for n in wanted if n not in posed})
    if missing:
        raise SkeletonMismatchError(
            f"armature '{obj.name}': the '{map_name}' bone map keys the controls "
            f"{', '.join(missing)}, which this rig lacks (regenerate the rig, or map its "
            "bones in the LDP panel)"
        )
    for bone, prop, _, _ in spec.switches:
        if prop not in posed[bone]:
            raise SkeletonMismatchError(
                f"armature '{obj.name}': bone '{bone}' has no property '{prop}' to switch"
            )
    for name in (*spec.controls, spec.root_control):
        if any(c.enabled and c.influence > 0 for c in posed[name].constraints):
            raise SkeletonMismatchError(
                f"armature '{obj.name}': control '{name}' has constraints of its own; mute "
                "them to bake onto it"
            )
    return []


def read_pose(obj, frame_time: float) -> Motion:
    """The evaluated pose of ``obj`` now as a one-frame world ``Motion``."""
    return read_rig(obj, frame_time)[0]


def basis_keys(rig: Rig, motion: Motion) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Pose-bone values that make the rig follow the world ``motion``: the hip's basis
    location ``(T, 3)`` and the basis rotation ``(T, 3, 3)`` of every mapped and chain bone."""
    obj, bones = rig.obj, rig.bones
    r_w, scale, shift = rig.world
    arm = r_w.T @ retarget.target_rotations(motion, rig.align)  # (T, 22, 3, 3)
    by_bone = {b: j for j, b in enumerate(bones) if b}
    data = obj.data.bones
    rest_rot = {b: _rot(np.array(data[b].matrix_local)) for b in (*by_bone, *rig.chain)}
    pose_rot: dict[str, np.ndarray] = {}
    basis: dict[str, np.ndarray] = {}
    if rig.spans:  # a spine bone standing for several segments: swung onto their chord
        joints = (motion_positions(motion) - shift) @ r_w  # armature axes (scale: no matter)
        for k, m, u, chord in rig.spans.values():
            top = arm[:, m]
            arm[:, k] = _swings(top @ chord, joints[:, u] - joints[:, k]) @ top
    base_rot = _rot(rig.hip_base)
    basis[bones[0]] = base_rot.T @ arm[:, 0]
    pose_rot[bones[0]] = arm[:, 0]
    order = sorted((*filter(None, bones[1:]), *rig.chain), key=lambda b: _depth(data[b]))
    for name in order:
        parent = data[name].parent.name
        base = pose_rot[parent] @ (rest_rot[parent].T @ rest_rot[name])
        if name in by_bone:
            basis[name] = np.swapaxes(base, -1, -2) @ arm[:, by_bone[name]]
            pose_rot[name] = arm[:, by_bone[name]]
        else:
            basis[name] = np.broadcast_to(rig.chain[name], base.shape).copy()
            pose_rot[name] = base @ rig.chain[name]
    hips = motion.root_positions + motion.offsets[0]  # the root joint, no FK needed
    head_arm = (hips - shift) @ r_w / scale
    lin = rig.hip_base[:3, :3]
    location = (head_arm - rig.hip_base[:3, 3]) @ np.linalg.inv(lin).T
    return location, basis


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles rad between rotations ``(..., 3, 3)``."""
    cos = (np.trace(np.swapaxes(a, -1, -2) @ b, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(cos, -1.0, 1.0))


def _with_rotation(basis: np.ndarray, rotation: np.ndarray) -> list:
    """The basis matrix ``(4, 4)`` with its rotation replaced (location and scale kept)."""
    out = np.array(basis)
    scales = np.linalg.norm(basis[:3, :3], axis=0)
    out[:3, :3] = rotation * scales
    return out.T.tolist()


@contextmanager
def _animation_muted(obj):
    """The object's action and NLA tracks switched off (drivers stay on), so that pose values
    set from Python survive a depsgraph update; everything is put back on exit."""
    adt = obj.animation_data
    if adt is None:
        yield
        return
    active = (adt.action, action_api.slot_identifier(obj))
    mutes = [(t, t.mute) for t in adt.nla_tracks]
    try:
        action_api.assign(obj, None)
        for track, _ in mutes:
            track.mute = True
        yield
    finally:
        for track, mute in mutes:
            track.mute = mute
        if active[0] is not None:
            action_api.assign(obj, *active)


def _swings(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Shortest rotations ``(n, 3, 3)`` taking directions ``a`` onto ``b`` ``(n, 3)`` (not
    opposite)."""
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    v, c = retarget.cross(a, b), np.sum(a * b, axis=-1)
    k = np.zeros(a.shape + (3,))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    k -= np.swapaxes(k, -1, -2)
    return np.eye(3) + k + (k @ k) / (1.0 + c)[:, None, None]


def solve_controls(rig: Rig, motion: Motion) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """``solving_controls`` run to the end: (root location ``(T, 3)``, control → basis
    rotations ``(T, 3, 3)``)."""
    return _finish(solving_controls(rig, motion))


def _finish(steps):
    """The return value of a generator, its yields ignored."""
    while True:
        try:
            next(steps)
        except StopIteration as done:
            return done.value


def solving_controls(rig: Rig, motion: Motion):
    """Control values that make the rig's joint bones follow the world ``motion``, as a
    generator: it yields the number of frames solved after each frame and returns the root
    control's basis location ``(T, 3)`` and the basis rotation ``(T, 3, 3)`` of every control
    (held controls: their pose at the first frame). Between its yields the rig shows the
    solve's pose; closing it early (``close()``) puts every value back, as finishing does.

    The controls hang from bones that Blender's constraints drive (Rigify's MCH bones), and
    a joint bone may follow its control only in part (Rigify's FK spine bones bend half way
    towards the chest and stretch to the next joint), so Blender evaluates the rig. Per frame,
    from the previous frame's values: each control's wanted world rotation is ``T = Q_j ·
    C_j`` (``Controls.align``) swung so that its joint bone's direction, as it now sits in
    the control's frame, points where the joint's bone points in ``motion``; its basis is
    ``Rot(E)ᵀ · T`` with ``E = pose · basis⁻¹`` its evaluated parent frame, turned with the
    new rotation of the nearest control above it (``_anchors``: one pass sets a whole chain);
    the root control is moved by the hip's offset measured at the pass's start; the rig is
    evaluated once per pass, until every control is within ``_SOLVE_RAD`` of what it wants,
    every joint bone's direction too, and the hip within ``_SOLVE_M`` (at most
    ``_SOLVE_PASSES``; about 32 ms a frame on Rigify's human rig with its face, here). The
    switches are set during the solve; all values are put back.
    """
    obj, ctl = rig.obj, rig.controls
    r_w, scale, shift = rig.world
    world = global_rotations(motion.rotations)  # (T, 22, 3, 3)
    rigid = r_w.T @ (world @ ctl.align[None])
    pointing = (r_w.T @ (world @ rig.align[None]))[..., 1]  # joint bones' y axes (T, 22, 3)
    hip_arm = (motion.root_positions + motion.offsets[0] - shift) @ r_w / scale
    posed = obj.pose.bones
    controls = [posed[n] for n in ctl.names]
    joints = [posed[n] for n in rig.bones]
    root, hip = posed[ctl.root], joints[0]
    anchors = _anchors(obj, ctl.names)
    order = sorted(range(len(controls)), key=lambda k: _anchor_depth(anchors, k))
    frames = motion.num_frames
    rotations = np.empty((frames, len(controls), 3, 3))
    location = np.empty((frames, 3))
    layer = bpy.context.view_layer
    before, props = _bone_values(obj), _switch_values(obj, ctl.switches)
    try:
        with _animation_muted(obj):
            _set_bone_values(obj, ctl.pose)
            for bone, prop, value, _ in ctl.switches:
                posed[bone][prop] = value
            obj.update_tag()
            layer.update()
            for t in range(frames):
                for _ in range(_SOLVE_PASSES):
                    pose = np.array([np.array(b.matrix) for b in controls])
                    basis = np.array([np.array(b.matrix_basis) for b in controls])
                    joint_y = _rot(np.array([np.array(b.matrix) for b in joints]))[..., 1]
                    current = _rot(pose)
                    inside = (np.swapaxes(current, -1, -2) @ joint_y[..., None])[..., 0]
                    want = _swings((rigid[t] @ inside[..., None])[..., 0], pointing[t]) @ rigid[t]
                    delta = hip_arm[t] - np.array(hip.head)
                    cos = np.clip(np.sum(joint_y * pointing[t], axis=-1), -1.0, 1.0)
                    worst = max(_angle(current, want).max(), np.arccos(cos).max())
                    rotations[t] = _rot(basis)
                    if worst < _SOLVE_RAD and scale * np.linalg.norm(delta) < _SOLVE_M:
                        break
                    parent = _rot(pose @ np.linalg.inv(basis))
                    for k in order:  # each parent frame moved with its anchor's new rotation
                        if anchors[k] >= 0:
                            a = anchors[k]
                            parent[k] = want[a] @ (current[a].T @ parent[k])
                    new = np.swapaxes(parent, -1, -2) @ want
                    for bone, m, r in zip(controls, basis, new, strict=True):
                        bone.matrix_basis = _with_rotation(m, r)
                    root_parent = np.array(root.matrix) @ np.linalg.inv(np.array(root.matrix_basis))
                    root.location = np.array(root.location) + np.linalg.solve(
                        root_parent[:3, :3], delta
                    )
                    layer.update()
                location[t] = root.location
                yield t + 1
    finally:
        _set_bone_values(obj, before)
        for (bone, prop, _, _), value in zip(ctl.switches, props, strict=True):
            posed[bone][prop] = value
        obj.update_tag()
    basis = {n: rotations[:, k] for k, n in enumerate(ctl.names)}
    for name in (ctl.root, *ctl.hold):
        mode, _, quat, euler, axis_angle, _ = ctl.pose[name]
        basis[name] = np.broadcast_to(_basis_rotation(mode, quat, euler, axis_angle),
                                      (frames, 3, 3)).copy()  # fmt: skip
    return location, basis


def _anchors(obj, names) -> list[int]:
    """Per control, the index of the nearest control above it in the bone hierarchy (through
    the MCH bones between them), or -1."""
    index = {n: k for k, n in enumerate(names)}
    out = []
    for name in names:
        bone = obj.data.bones[name].parent
        while bone is not None and bone.name not in index:
            bone = bone.parent
        out.append(index[bone.name] if bone is not None else -1)
    return out


def _anchor_depth(anchors: list[int], k: int) -> int:
    depth = 0
    while anchors[k] >= 0 and depth <= len(anchors):
        k, depth = anchors[k], depth + 1
    return depth


def _basis_rotation(mode, quat, euler, axis_angle) -> np.ndarray:
    """A pose bone's basis rotation ``(3, 3)`` from its stored values."""
    if mode in _EULER:
        return retarget.euler_to_matrix(np.array(euler), mode)
    if mode == "AXIS_ANGLE":
        import mathutils

        angle, *axis = axis_angle
        return np.array(mathutils.Matrix.Rotation(angle, 3, axis))
    return retarget.quaternion_to_matrix(np.array(quat) / np.linalg.norm(quat))


def _switch_values(obj, switches) -> list[float]:
    return [float(obj.pose.bones[bone][prop]) for bone, prop, _, _ in switches]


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
                adt = obj.animation_data
                tracks = [adt.nla_tracks.get(n) for n in (REACTION_TRACK, OFFSET_TRACK)]
                track = [t for t in tracks if t is not None]
                active = (adt.action, action_api.slot_identifier(obj))
                muted = [t.mute for t in track]
                switches = [(s.name, s.prop) for s in obj.ldp.saved_switches]
                props = [obj.pose.bones[b][p] for b, p in switches]
                swapped.append((obj, track, active, _bone_values(obj), muted, switches, props))
                for t in track:
                    t.mute = True
                if adt.action is not None and adt.action == obj.ldp.baked_action:  # legacy
                    action_api.assign(obj, obj.ldp.previous_action, obj.ldp.previous_slot)
                _restore_saved_bones(obj)
                _restore_switches(obj)
        yield
    finally:
        for obj, track, (action, slot), values, muted, switches, props in reversed(swapped):
            for t, mute in zip(track, muted, strict=True):
                t.mute = mute
            if obj.animation_data.action != action:
                action_api.assign(obj, action, slot)
            _set_bone_values(obj, values)
            for (bone, prop), value in zip(switches, props, strict=True):
                obj.pose.bones[bone][prop] = value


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


def _save_switches(obj, switches) -> None:
    saved = obj.ldp.saved_switches
    saved.clear()
    for bone, prop, _, _ in switches:
        item = saved.add()
        item.name, item.prop = bone, prop
        item.value = float(obj.pose.bones[bone][prop])


def _restore_switches(obj) -> None:
    for item in obj.ldp.saved_switches:
        bone = obj.pose.bones.get(item.name)
        if bone is not None and item.prop in bone:
            bone[item.prop] = item.value


class _CurveWriter:
    """Writes F-curves into one action (``action_api.CurveSet``), all keyed LINEAR on the same
    ``frames`` ``(T,)``, the bulk way (``keyframe_points.add`` + ``foreach_set``). The
    interpolation goes in as uint8, the type Blender stores it in, so it is copied in one go
    rather than converted key by key (8× faster)."""

    def __init__(self, curves, frames: np.ndarray):
        self._curves = curves
        self._co = np.empty((len(frames), 2), dtype=np.float32)
        self._co[:, 0] = frames
        self._linear = np.full(len(frames), _LINEAR, dtype=np.uint8)

    def add(self, data_path: str, index: int, group: str, values: np.ndarray) -> None:
        """One F-curve ``data_path[index]`` in channel group ``group`` with ``values`` ``(T,)``."""
        fcurve = self._curves.new(data_path, index, group)
        points = fcurve.keyframe_points
        points.add(len(self._co))
        self._co[:, 1] = values
        points.foreach_set("co", self._co.ravel())
        points.foreach_set("interpolation", self._linear)
        fcurve.update()


def _rotation_channels(obj, basis: dict, start: dict) -> dict[str, tuple[str, np.ndarray]]:
    """Per bone (property, values ``(T, n)``) of its basis rotations ``(T, 3, 3)`` in the
    bone's rotation mode, converted in one batch per mode (axis-angle bones are switched to
    quaternions; ``clear_bake`` restores the mode), starting on the side of ``start`` (bone
    → the user's values at the first frame)."""
    by_mode: dict[str, list[str]] = {}
    for name in basis:
        bone = obj.pose.bones[name]
        if bone.rotation_mode not in _EULER:
            bone.rotation_mode = "QUATERNION"
        by_mode.setdefault(bone.rotation_mode, []).append(name)
    out = {}
    for mode, names in by_mode.items():
        rot = np.stack([basis[n] for n in names], axis=1)  # (T, n, 3, 3)
        if mode == "QUATERNION":
            values, prop = retarget.quaternions(rot), "rotation_quaternion"
        else:
            values, prop = retarget.matrix_to_euler(rot, mode), "rotation_euler"
        for k, name in enumerate(names):
            track, first = values[:, k], start.get(name)
            if first is not None and len(first) == track.shape[1]:
                if prop == "rotation_quaternion" and track[0] @ first < 0:
                    track = -track
                elif prop == "rotation_euler":
                    track = track + 2 * np.pi * np.round((first - track[0]) / (2 * np.pi))
            out[name] = (prop, track)
    return out


@dataclass
class Keys:
    """The values a bake keys, computed before anything is written (``keys_for``).

    location: the root's basis location ``(U, 3)``; basis: keyed bone → basis rotations
    ``(U, 3, 3)``; positions: the motion's world joints ``(U, 22, 3)`` m; all on the frames
    ``first`` ``(U,)`` of the motion (``retarget.distinct_frames``), ``inverse`` ``(T,)``
    giving every frame's row.
    """

    location: np.ndarray
    basis: dict
    positions: np.ndarray
    first: np.ndarray
    inverse: np.ndarray


def keys_for(rig: Rig, motion: Motion):
    """The keys that make ``rig`` follow the world ``motion``, as a generator returning
    ``Keys``: a rig keyed through its controls (``solving_controls``) yields the frames solved
    so far after each frame (closing it early changes nothing); other rigs never yield."""
    if rig.controls is not None:  # warm-started frame by frame: every frame is solved
        location, basis = yield from solving_controls(rig, motion)
        every = np.arange(motion.num_frames)
        return Keys(location, basis, motion_positions(motion), every, every)
    first, inverse = retarget.distinct_frames(motion)  # a repeated frame is computed once
    part = Motion(motion.offsets, motion.root_positions[first], motion.rotations[first],
                  motion.frame_time)  # fmt: skip
    location, basis = basis_keys(rig, part)
    return Keys(location, basis, motion_positions(part), first, inverse)


def write_bake(
    rig: Rig,
    motion: Motion,
    net_force: np.ndarray,
    frame_start: int,
    blend_in: int = 0,
    blend_back: int = 0,
    keys: Keys | None = None,
) -> None:
    """Bake ``motion`` (world, one frame per Blender frame from ``frame_start``) and the
    net force ``(T, 4)`` [F_x N, F_y N, τ_θ N·m, τ_φ N·m] into a reaction action on an NLA
    track of ``rig.obj``, blending in over ``blend_in`` frames from the user's animation;
    with ``blend_back`` > 0 the user's animation takes over again over that many frames
    once the character is at rest (``add_blend_back``). ``keys``: from ``keys_for`` (computed
    here when None).

    A previous LDP bake is cleared first; what was there is kept in ``obj.ldp`` so that
    ``clear_bake`` restores it.
    """
    obj = rig.obj
    if keys is None:
        keys = _finish(keys_for(rig, motion))
    location, basis, inverse = keys.location, keys.basis, keys.inverse
    if obj.ldp.baked:
        clear_bake(obj)
    settings = obj.ldp
    settings.had_animation_data = obj.animation_data is not None
    user = obj.animation_data.action if obj.animation_data else None
    settings.previous_action = user
    settings.previous_slot = action_api.slot_identifier(obj)
    offset = [rig.controls.offset] if rig.controls is not None else []
    _save_bones(obj, [*basis, *(n for n in offset if n not in basis)])
    switches = rig.controls.switches if rig.controls is not None else ()
    _save_switches(obj, switches)
    frames = frame_start + np.arange(motion.num_frames, dtype=np.float64)
    action = action_api.new_action(obj, f"{obj.name}.LDP")
    slot = action_api.slot_identifier(obj)
    curves = _CurveWriter(action_api.CurveSet(obj, action), frames)
    rotations = {
        name: (prop, values[inverse])
        for name, (prop, values) in _rotation_channels(obj, basis, rig.start_values or {}).items()
    }
    for name, (prop, values) in rotations.items():
        path = f'pose.bones["{bpy.utils.escape_identifier(name)}"].{prop}'
        for i in range(values.shape[1]):
            curves.add(path, i, name, values[:, i])
    hip = obj.pose.bones[rig.root]
    for i in range(3):
        curves.add(hip.path_from_id("location"), i, hip.name, location[inverse, i])
    for bone, prop, value, _ in switches:
        path = f'pose.bones["{bpy.utils.escape_identifier(bone)}"]["{prop}"]'
        curves.add(path, 0, bone, np.full(len(frames), value))
    for k, (prop, description) in enumerate(FORCE_PROPS):
        obj[prop] = float(net_force[0, k])
        obj.id_properties_ui(prop).update(description=description)
        curves.add(f'["{prop}"]', 0, _FORCE_GROUP, net_force[:, k])
    action_api.assign(obj, None)
    scene = bpy.context.scene
    if user is not None:
        span = (min(scene.frame_start, frame_start), max(scene.frame_end, frames[-1]))
        action_api.add_strip(obj, USER_TRACK, user, settings.previous_slot, span)
    span, fade, onset = (frames[0], frames[-1]), None, 0
    if user is not None:  # the reaction strip starts early, at influence 0 until it moves
        onset = retarget.first_motion_frame(keys.positions)
        onset = None if onset is None else int(keys.first[onset])
        first = frame_start + max((onset or 0) - 1, 0)
        span = (min(scene.frame_start, frame_start), frames[-1])
        fade = (first, first + max(int(blend_in), 0))
    track = action_api.add_strip(obj, REACTION_TRACK, action, slot, span, fade)
    track.mute = onset is None  # never moved: the user's animation plays on
    settings.baked_action = action
    settings.baked = True
    settings.back_frame = 0
    if blend_back > 0 and user is not None and onset is not None:
        rest = retarget.rest_frame(keys.positions[inverse], motion.frame_time, onset)
        if rest is not None:
            add_blend_back(rig, motion, frame_start, rest, int(blend_back), rotations)


def _heading(joints: np.ndarray) -> float:
    """Azimuth rad of the body's forward axis (``retarget.body_frame``) of joints ``(22, 3)``."""
    forward = retarget.body_frame(joints)[:, 0]
    return float(np.arctan2(forward[1], forward[0]))


def add_blend_back(
    rig: Rig, motion: Motion, frame_start: int, rest: int, frames: int, rotations: dict
) -> None:
    """From Blender frame ``frame_start + rest`` (``motion``'s frame ``rest``: the character
    at rest) on, the user's animation again, moved on the floor to where the reaction left
    the character, blending in over ``frames`` (an action on ``OFFSET_TRACK`` above the
    reaction, its influence keyed 0 → 1).

    That action holds, per frame up to the scene's end, every channel the reaction keys
    (``rotations``: bone → (property, reaction values ``(T, n)``); the root's location; the
    switches) as the user's animation evaluates it with the reaction muted, quaternions on
    the reaction's side. The displacement goes on the offset control (``Controls.offset``,
    else the hip): its evaluated world matrix is moved by ``D = Tr(h_r) · Rz(ψ) · Tr(−h_u)``,
    with ``h_u``, ``h_r`` the user's and the reaction's hip on the floor (z = 0) at the rest
    frame and ``ψ`` the reaction's heading change there (the body's forward axis of the
    reaction's joints against the user's), and keyed back as basis ``E⁻¹ · W⁻¹ · D · W ·
    M`` (``E`` its evaluated parent frame, ``W`` the object's matrix, ``M`` its pose). It
    is sampled at bake time: bake again after editing the animation."""
    obj, settings = rig.obj, rig.obj.ldp
    frame = frame_start + rest
    reaction = motion_positions(motion)[rest]
    scene = bpy.context.scene
    current, end = scene.frame_current, max(scene.frame_end, frame + 1)
    track = obj.animation_data.nla_tracks[REACTION_TRACK]
    posed = obj.pose.bones
    root = posed[rig.root]
    mover = posed[rig.controls.offset] if rig.controls is not None else root
    count = end - frame + 1
    own = {name: np.empty((count, len(values[0]))) for name, (_, values) in rotations.items()}
    own_root = np.empty((count, 3))
    mover_pose, mover_parent = np.empty((count, 4, 4)), np.empty((count, 4, 4))
    switches = rig.controls.switches if rig.controls is not None else ()
    own_switch = np.empty((count, len(switches)))
    user = np.zeros((NUM_JOINTS, 3))
    try:
        track.mute = True
        for k in range(count):
            scene.frame_set(frame + k)
            if k == 0:
                for j, name in enumerate(rig.bones):
                    if name:
                        user[j] = obj.matrix_world @ posed[name].head
            for name, (prop, _) in rotations.items():
                own[name][k] = getattr(posed[name], prop)
            own_root[k] = root.location
            mover_pose[k] = np.array(mover.matrix)
            mover_parent[k] = mover_pose[k] @ np.linalg.inv(np.array(mover.matrix_basis))
            own_switch[k] = [posed[bone][prop] for bone, prop, _, _ in switches]
    finally:
        track.mute = False
        scene.frame_set(current)
    yaw = _heading(reaction) - _heading(user)
    move = np.eye(4)
    move[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    move[:2, 3] = reaction[0, :2] - move[:2, :2] @ user[0, :2]
    world = np.array(obj.matrix_world)
    moved = np.linalg.inv(mover_parent) @ (np.linalg.inv(world) @ move @ world @ mover_pose)
    moved_rot = _rot(moved)
    if mover.name in own:  # the hip on most rigs: its rotation channels are the reaction's
        prop = rotations[mover.name][0]
        if prop == "rotation_quaternion":
            own[mover.name] = retarget.quaternions(moved_rot)
        else:
            euler = retarget.matrix_to_euler(moved_rot, mover.rotation_mode)
            own[mover.name] = euler + 2 * np.pi * np.round((own[mover.name][:1] - euler[:1])
                                                           / (2 * np.pi))  # fmt: skip
    back = action_api.new_action(obj, f"{obj.name}.LDP back")
    slot = action_api.slot_identifier(obj)
    keyed = np.arange(frame, end + 1, dtype=np.float64)
    curves = _CurveWriter(action_api.CurveSet(obj, back), keyed)
    for name, (prop, values) in rotations.items():
        track_values = own[name]
        if prop == "rotation_quaternion":
            track_values = retarget.make_continuous(track_values)
            if track_values[0] @ values[rest] < 0:
                track_values = -track_values
        path = f'pose.bones["{bpy.utils.escape_identifier(name)}"].{prop}'
        for i in range(track_values.shape[1]):
            curves.add(path, i, name, track_values[:, i])
    if mover.name not in own and mover.rotation_mode == "QUATERNION":  # Rigify's root
        quats = retarget.quaternions(moved_rot)
        if quats[0] @ np.array(mover.rotation_quaternion) < 0:
            quats = -quats
        path = mover.path_from_id("rotation_quaternion")
        for i in range(4):
            curves.add(path, i, mover.name, quats[:, i])
    elif mover.name not in own and mover.rotation_mode in _EULER:
        euler = retarget.matrix_to_euler(moved_rot, mover.rotation_mode)
        path = mover.path_from_id("rotation_euler")
        for i in range(3):
            curves.add(path, i, mover.name, euler[:, i])
    located = {root.name: (root, own_root)}
    located[mover.name] = (mover, moved[:, :3, 3])  # the root itself on most rigs
    for bone, values in located.values():
        path = bone.path_from_id("location")
        for i in range(3):
            curves.add(path, i, bone.name, values[:, i])
    for k, (bone, prop, _, _) in enumerate(switches):  # the user's IK/FK settings again
        path = f'pose.bones["{bpy.utils.escape_identifier(bone)}"]["{prop}"]'
        curves.add(path, 0, bone, own_switch[:, k])
    action_api.assign(obj, None)
    action_api.add_strip(obj, OFFSET_TRACK, back, slot, (frame, end), (frame, frame + frames))
    settings.back_action = back
    settings.back_frame = frame


def clear_bake(obj) -> None:
    """Undo ``write_bake`` on ``obj``: the user's action (unchanged), bone values and modes
    come back; the reaction action, the NLA tracks and the force properties are removed."""
    settings = obj.ldp
    if not settings.baked:
        return
    baked, back = settings.baked_action, settings.back_action
    for track in (OFFSET_TRACK, REACTION_TRACK, USER_TRACK, LEGACY_STASH_TRACK):
        action_api.remove_track(obj, track)
    action_api.assign(obj, settings.previous_action, settings.previous_slot)
    _restore_saved_bones(obj)
    _restore_switches(obj)
    for prop, _ in FORCE_PROPS:
        if prop in obj:
            del obj[prop]
    settings.baked_action = None
    settings.previous_action = None
    settings.previous_slot = ""
    settings.saved_bones.clear()
    settings.saved_switches.clear()
    settings.back_action = None
    settings.back_frame = 0
    settings.baked = False
    for action in (baked, back):
        if action is not None:
            bpy.data.actions.remove(action)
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
