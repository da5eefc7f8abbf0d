"""Retargeting between the 22-joint FZJ skeleton and any humanoid rig (numpy only, no bpy).

Frames: world metres, +z up. Rotations are 3×3 matrices acting on column vectors.

The prediction runs on the rig's own proportions: a one-frame FZJ ``Motion`` is built from
the rig's pose at the push frame (``source_motion``), the core predicts it, and every mapped
bone then follows its joint's world rotation through a constant alignment ``A_j``
(``target_rotations``). The alignment comes from the rest poses:

* ``C`` rotates the FZJ reference body (standing, facing +x, z up) onto the rig's rest pose
  as a whole (``body_frame`` of each: forward, left, up from the hips and the spine);
* per joint, the FZJ rest frame ``G_j = S_j · C`` where ``S_j`` takes the FZJ bone towards
  the joint's child, rotated by ``C``, onto the rig's rest bone towards that child (one
  child: of all such rotations the one that keeps the body's forward axis — its left axis
  for bones that point forward, the feet — as fixed as it can, so that a T-pose arm is the
  FZJ arm lifted sideways, without a twist), the best-fit rotation over the children (hip
  and chest, Kabsch), or the parent's ``G`` (leaf joints: head, hands, toes);
* ``A_j = G_jᵀ · B_j``, ``B_j`` the rig bone's world rest rotation (any roll, any axes).

At the push frame the joint's world rotation is ``B_j(F) · A_jᵀ`` (the bone's motion since
its rest, applied to the FZJ rest frame), its local rotation follows from the parent's, and
the offsets are the rig's own bone vectors at that frame in the parent joint's frame, so the
``Motion`` reproduces the rig's joint positions exactly. A predicted world rotation ``Q_j(t)``
goes back as the bone rotation ``Q_j(t) · A_j``; every bone direction then moves exactly as
its FZJ joint does.
"""

from __future__ import annotations

import math

import numpy as np

from ldp_core.bvh import Motion
from ldp_core.kinematics import global_rotations
from ldp_core.rotations import matrix_to_quaternion, quaternion_to_matrix
from ldp_core.skeleton import NUM_JOINTS, PARENTS

__all__ = ["matrix_to_quaternion", "quaternion_to_matrix"]  # re-exported for the add-on

CHILDREN: tuple[tuple[int, ...], ...] = tuple(
    tuple(c for c, p in enumerate(PARENTS) if p == j) for j in range(NUM_JOINTS)
)
_PARENT0 = np.array([max(p, 0) for p in PARENTS])
#: Stature / height of the head joint (joint_5) above the lowest foot joint: the head joint
#: sits at the base of the skull (the FZJ default body: head joint 1.58 m, stature ≈ 1.71 m).
STATURE_PER_HEAD_JOINT = 1.08
#: Body mass index used when a character's mass is unset, kg/m².
DEFAULT_BMI = 22.0


def mass_from_height(head_joint_height_m: float) -> float:
    """Default body mass kg = ``DEFAULT_BMI`` × stature², stature = ``STATURE_PER_HEAD_JOINT``
    × the head joint's height above the lowest foot joint (m)."""
    stature = STATURE_PER_HEAD_JOINT * float(head_joint_height_m)
    return DEFAULT_BMI * stature * stature


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` of vectors ``(..., 3)``: ``np.cross``'s arithmetic (each component one
    product minus another, so the same bits) without its overhead (~30 µs a call)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape == b.shape == (3,):
        (a0, a1, a2), (b0, b1, b2) = a.tolist(), b.tolist()
        return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
    out = np.empty(np.broadcast(a, b).shape)
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        out[..., i] = a[..., j] * b[..., k] - a[..., k] * b[..., j]
    return out


def _length(v: np.ndarray) -> float:
    """``np.linalg.norm`` of one vector ``(3,)`` (its arithmetic, a fifth of its time)."""
    return math.sqrt(v.dot(v))


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    norm = np.sqrt(np.add.reduce(v * v, axis=-1, keepdims=True))  # np.linalg.norm's sum
    if (norm < 1e-9).any():
        raise ValueError(f"{what}: zero-length vector (two mapped joints at the same place)")
    return v / norm


def body_frame(heads: np.ndarray) -> np.ndarray:
    """Rotation ``(3, 3)`` whose columns are the body's forward, left and up axes, from joint
    positions ``(22, 3)``: up from the ankles' midpoint to the neck, left from the right hip
    to the left hip (made perpendicular to up), forward = left × up."""
    up = _unit(heads[4] - 0.5 * (heads[16] + heads[20]), "body up (ankles to neck)")
    left = heads[18] - heads[14]
    left = _unit(left - (left @ up) * up, "body left (right hip to left hip)")
    return np.column_stack([cross(left, up), left, up])


def snap_to_axes(rotation: np.ndarray) -> np.ndarray:
    """The rotation ``(3, 3)`` made of ±unit axes that is nearest to ``rotation``."""
    best, best_score = np.eye(3), -np.inf
    for perm in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)):
        for signs in np.ndindex(2, 2, 2):
            cand = np.zeros((3, 3))
            for col, (row, sign) in enumerate(zip(perm, signs, strict=True)):
                cand[row, col] = 1.0 if sign == 0 else -1.0
            if np.linalg.det(cand) > 0 and np.sum(cand * rotation) > best_score:
                best, best_score = cand, float(np.sum(cand * rotation))
    return best


#: The spine joints between the hip and the neck (``ldp_core.skeleton``), and the FZJ rest
#: lengths m of the segments ending at joints 1–4 (hip → spine 1 … spine 3 → neck) of the
#: built-in body (``ldp_core.scene.default_pose``).
SPINE = (1, 2, 3)
_NECK = 4
_SPINE_LENGTHS = (0.10830759, 0.09886897, 0.09875806, 0.13653044)


def spine_fill(mapped) -> dict[int, tuple[int, int, float]]:
    """Where the unmapped spine joints go: per spine joint v without a bone (``mapped``: 22
    booleans), ``(a, u, f)``: it lies at ``a + f · (u − a)`` between the mapped joint a below
    it (a spine joint or the hip) and the mapped one u above it (a spine joint or the neck),
    ``f`` the FZJ rest proportion of the segments from a to v among those from a to u."""
    out = {}
    for v in SPINE:
        if mapped[v]:
            continue
        a = max([0, *(k for k in SPINE if k < v and mapped[k])])
        u = min([_NECK, *(k for k in SPINE if k > v and mapped[k])])
        lengths = _SPINE_LENGTHS[a:u]  # segments a → a + 1 … u − 1 → u
        out[v] = (a, u, float(sum(lengths[: v - a]) / sum(lengths)))
    return out


def fill_spine(heads: np.ndarray, fill: dict) -> np.ndarray:
    """Joint positions ``(..., 22, 3)`` with each unmapped spine joint of ``fill``
    (``spine_fill``) placed between its mapped neighbours (a copy)."""
    out = np.array(heads, dtype=np.float64)
    for v, (a, u, f) in fill.items():
        out[..., v, :] = out[..., a, :] + f * (out[..., u, :] - out[..., a, :])
    return out


def own_reference(rest_offsets: np.ndarray) -> np.ndarray:
    """FZJ reference offsets ``(22, 3)`` for a rig with the FZJ bones whose rest offsets (in
    its armature axes) are ``rest_offsets``: those offsets, turned by the axis-aligned
    rotation that makes them face +x with +z up (none for rigs made by the add-on or by
    Blender's BVH importer, whose rest already does)."""
    off = np.asarray(rest_offsets, dtype=np.float64)
    heads = np.zeros((NUM_JOINTS, 3))
    for j, p in enumerate(PARENTS):
        if p >= 0:
            heads[j] = heads[p] + off[j]
    return off @ snap_to_axes(body_frame(heads))


def swing(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The shortest rotation ``(3, 3)`` taking direction ``a`` onto direction ``b``."""
    a, b = _unit(a, "swing from"), _unit(b, "swing to")
    axis = cross(a, b)
    sin, cos = _length(axis), float(a @ b)
    if sin < 1e-12:
        if cos > 0:
            return np.eye(3)
        helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        axis = _unit(cross(a, helper), "swing axis")
        return 2.0 * np.outer(axis, axis) - np.eye(3)  # 180° about an axis perpendicular to a
    k = axis / sin
    skew = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + sin * skew + (1.0 - cos) * skew @ skew


def _about(axis: np.ndarray, angle: float) -> np.ndarray:
    k = axis / _length(axis)
    skew = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * skew + (1.0 - np.cos(angle)) * skew @ skew


def swing_keeping(a: np.ndarray, b: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Of the rotations taking direction ``a`` onto ``b``, the one that moves the direction
    ``keep`` least: the shortest swing, then a twist about ``b`` that turns the swung
    ``keep`` back towards ``keep`` (the shortest swing when ``keep`` is along ``b``)."""
    base = swing(a, b)
    b = _unit(b, "swing to")
    moved = base @ keep
    u, v = moved - (moved @ b) * b, keep - (keep @ b) * b
    if _length(u) < 1e-6 or _length(v) < 1e-6:
        return base
    angle = np.arctan2(cross(u, v) @ b, u @ v)
    return _about(b, angle) @ base


def best_rotation(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The rotation ``R`` minimising ``Σ |R·src_i − dst_i|²`` (Kabsch), vectors ``(n, 3)``."""
    u, _, vt = np.linalg.svd(dst.T @ src)
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    return u @ np.diag([1.0, 1.0, d]) @ vt


def rest_frames(rest_heads: np.ndarray, reference_offsets: np.ndarray) -> np.ndarray:
    """World FZJ rest frame ``G_j`` ``(22, 3, 3)`` of every joint on the rig's rest pose.

    rest_heads: the rig's rest joint positions ``(22, 3)`` (world m); reference_offsets: the
    FZJ bone offsets ``(22, 3)`` whose zero-rotation pose is the FZJ rest (m).
    """
    ref = np.asarray(reference_offsets, dtype=np.float64)
    ref_heads = np.zeros((NUM_JOINTS, 3))
    for j, p in enumerate(PARENTS):
        if p >= 0:
            ref_heads[j] = ref_heads[p] + ref[j]
    whole = body_frame(rest_heads) @ body_frame(ref_heads).T
    frames = np.empty((NUM_JOINTS, 3, 3))
    for j in range(NUM_JOINTS):
        kids = CHILDREN[j]
        if not kids:
            frames[j] = frames[PARENTS[j]]
            continue
        src = ref[list(kids)] @ whole.T
        dst = rest_heads[list(kids)] - rest_heads[j]
        if len(kids) > 1:
            fix = best_rotation(src, dst)
        else:
            forward, left = whole[:, 0], whole[:, 1]
            along = abs(_unit(dst[0], "bone") @ forward) > 0.7  # feet and toes point forward
            fix = swing_keeping(src[0], dst[0], left if along else forward)
        frames[j] = fix @ whole
    return frames


def alignment(rest_heads, rest_rotations, reference_offsets) -> np.ndarray:
    """Per joint ``A_j = G_jᵀ · B_j`` ``(22, 3, 3)``: the rig bone's world rest rotation
    ``rest_rotations`` ``(22, 3, 3)`` in the joint's FZJ rest frame (``rest_frames``)."""
    frames = rest_frames(np.asarray(rest_heads, np.float64), reference_offsets)
    return np.swapaxes(frames, -1, -2) @ np.asarray(rest_rotations, np.float64)


def source_motion(pose_heads, pose_rotations, align, frame_time: float) -> Motion:
    """The one-frame FZJ ``Motion`` of the rig's pose: mapped bone heads ``(22, 3)`` and world
    rotations ``(22, 3, 3)`` at the push frame, alignment ``(22, 3, 3)`` from ``alignment``.
    Forward kinematics of the result gives ``pose_heads`` exactly."""
    heads = np.asarray(pose_heads, dtype=np.float64)
    world = np.asarray(pose_rotations, dtype=np.float64) @ np.swapaxes(align, -1, -2)
    local = np.swapaxes(world[_PARENT0], -1, -2) @ world
    local[0] = world[0]
    offsets = (np.swapaxes(world[_PARENT0], -1, -2) @ (heads - heads[_PARENT0])[..., None])[..., 0]
    offsets[0] = 0.0
    return Motion(offsets, heads[None, 0], local[None], frame_time)


def target_rotations(motion: Motion, align: np.ndarray) -> np.ndarray:
    """World rotations ``(T, 22, 3, 3)`` of the mapped bones following ``motion``."""
    return global_rotations(motion.rotations) @ align[None]


def distinct_frames(motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """The frames of ``motion`` that differ from the frame before, bit for bit (frame 0
    always), ``(U,)``, and per frame the index among those of the one it equals ``(T,)``:
    ``x[first][inverse]`` is ``x`` for anything computed frame by frame from the motion, so a
    character standing still (most of a crowd's bystanders) is computed on one frame."""
    rot, root = motion.rotations, motion.root_positions
    changed = np.ones(len(root), dtype=bool)
    changed[1:] = (rot[1:] != rot[:-1]).any(axis=(1, 2, 3)) | (root[1:] != root[:-1]).any(axis=1)
    return np.flatnonzero(changed), np.cumsum(changed) - 1


def first_motion_frame(positions: np.ndarray, tolerance_m: float = 5e-4) -> int | None:
    """The first frame of joint positions ``(T, 22, 3)`` m where a joint is more than
    ``tolerance_m`` away from where it was at frame 0, or None when nobody moves."""
    moved = np.abs(positions - positions[:1]).max(axis=(1, 2)) > tolerance_m
    return int(np.argmax(moved)) if moved.any() else None


#: Joint speed m/s below which a character counts as at rest (``rest_frame``).
REST_SPEED = 0.05


def rest_frame(positions: np.ndarray, frame_time: float, after: int = 0) -> int | None:
    """The first frame k > ``after`` of joint positions ``(T, 22, 3)`` m from which on every
    joint moves slower than ``REST_SPEED`` until the last frame, or None when the character
    still moves in the last second of frames or never comes to rest."""
    speed = np.linalg.norm(np.diff(positions, axis=0), axis=-1).max(axis=1) / frame_time
    moving = np.flatnonzero(speed >= REST_SPEED)
    k = int(moving[-1]) + 2 if moving.size else 1  # speed[i]: frames i → i + 1
    k = max(k, after + 1)
    return k if k < len(positions) - 1 else None


def make_continuous(quats: np.ndarray) -> np.ndarray:
    """Flip quaternion signs along axis 0 (time) so that neighbours have dot >= 0 (``q`` and
    ``-q`` are one rotation; keys must not take the long way round). quats ``(T, ..., 4)``."""
    q = np.array(quats, dtype=np.float64)
    if q.shape[0] > 1:
        dots = np.sum(q[1:] * q[:-1], axis=-1)
        q[1:] *= np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=0)[..., None]
    return q


def quaternions(matrices: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(T, ..., 3, 3)`` → Blender quaternions ``(T, ..., 4)`` (w, x, y, z),
    continuous in time."""
    return make_continuous(matrix_to_quaternion(matrices))


_AXIS = {"X": 0, "Y": 1, "Z": 2}


def _axis_rotation(axis: int, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    i, k = (axis + 1) % 3, (axis + 2) % 3
    out[..., axis, axis] = 1.0
    out[..., i, i], out[..., i, k], out[..., k, i], out[..., k, k] = c, -s, s, c
    return out


def euler_to_matrix(angles: np.ndarray, order: str) -> np.ndarray:
    """Blender Euler angles ``(..., 3)`` rad (x, y, z) in rotation mode ``order`` ('XYZ' …:
    the first letter's rotation is applied first) → matrices ``(..., 3, 3)``."""
    angles = np.asarray(angles, dtype=np.float64)
    out = np.broadcast_to(np.eye(3), angles.shape[:-1] + (3, 3)).copy()
    for letter in order:
        axis = _AXIS[letter]
        out = _axis_rotation(axis, angles[..., axis]) @ out
    return out


def matrix_to_euler(matrices: np.ndarray, order: str) -> np.ndarray:
    """Rotation matrices ``(T, ..., 3, 3)`` → Blender Euler angles ``(T, ..., 3)`` rad in
    ``order``, each angle unwrapped in time (no ±2π jumps between keys)."""
    m = np.asarray(matrices, dtype=np.float64)
    a, b, c = (_AXIS[letter] for letter in order)  # R = R_c · R_b · R_a
    sign = 1.0 if (b - a) % 3 == 1 else -1.0  # even permutation (XYZ, YZX, ZXY)
    mid = np.arcsin(np.clip(-sign * m[..., c, a], -1.0, 1.0))
    first = np.arctan2(sign * m[..., c, b], m[..., c, c])
    last = np.arctan2(sign * m[..., b, a], m[..., a, a])
    out = np.empty(m.shape[:-2] + (3,))
    out[..., a], out[..., b], out[..., c] = first, mid, last
    return np.unwrap(out, axis=0) if out.shape[0] > 1 else out
