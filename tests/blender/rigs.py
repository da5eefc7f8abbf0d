"""Humanoid rigs of other conventions, built by the tests (imports bpy).

A rig is made from FZJ-like joint positions (``body_joints``: standing, facing +x, z up,
metres) and a convention: its bone names (a preset of ``blender_addon/bone_maps``), the
axes its armature data is written in (Y-up, centimetres …), the object transform that
stands it in the world (FBX's 90° about X and 0.01 scale, a rotated parent empty …), its
facing, bone rolls, the extra bones real rigs have (fingers, twist bones, a root bone, bones
between the mapped spine bones) and an idle animation of its own.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import bpy
import numpy as np

from ldp_core.bvh import Motion
from ldp_core.kinematics import motion_positions
from ldp_core.rotations import euler_zyx_deg_to_matrix
from ldp_core.scene import default_pose
from ldp_core.skeleton import PARENTS

#: Also loaded by path by ``scripts/bench/bench_bake.py --rigs retargeted`` and
#: ``scripts/reports/render_rigs.py``.
MAPS = Path(__file__).resolve().parents[2] / "blender_addon" / "bone_maps"


def preset_bones(preset: str) -> list[str]:
    """The 22 bone names of a shipped preset, in joint order."""
    data = json.loads((MAPS / f"{preset}.json").read_text())
    return list(data["bones"].values())


def body_joints(height: float, legs: float = 1.0, arms: float = 1.0, arm_lift_deg=80.0):
    """Joint positions ``(22, 3)`` m of a standing body (facing +x, z up, feet on z = 0) with
    the arms lifted sideways by ``arm_lift_deg`` (80: a T-pose, 35: an A-pose), the legs and
    arms scaled by ``legs`` and ``arms``, and the head joint at ``height`` × 0.92."""
    body = default_pose()
    offsets = body.offsets.copy()
    offsets[[15, 16, 17, 19, 20, 21]] *= legs
    offsets[[7, 8, 9, 11, 12, 13]] *= arms
    angles = np.zeros((22, 3))
    angles[7, 2], angles[11, 2] = -arm_lift_deg, arm_lift_deg  # (z, y, x): about forward x
    rot = euler_zyx_deg_to_matrix(angles)[None]
    pos = motion_positions(Motion(offsets, np.zeros((1, 3)), rot))[0]
    pos -= [pos[0, 0], pos[0, 1], pos[[17, 21], 2].min()]
    return pos * (0.92 * height / pos[5, 2])


@dataclass
class Convention:
    """How a rig stores itself. ``data``: body axes → armature data axes (3×3, may scale);
    ``object_matrix``: the armature object's matrix_basis (4×4); ``parent_matrix``: an
    empty it is parented to (None: no parent); ``standing``: the same rig placed at ``spot``
    facing +x without a parent (``placed``); ``extra``: (name, parent, head offset from
    the parent's head in body axes m); ``between``: (name, joint a, joint b) bones inserted
    halfway between two mapped bones; ``root``: a bone at the origin above the hip."""

    preset: str
    data: np.ndarray = field(default_factory=lambda: np.eye(3))
    object_matrix: np.ndarray = field(default_factory=lambda: np.eye(4))
    parent_matrix: np.ndarray | None = None
    extra: tuple = ()
    between: tuple = ()
    root: str | None = None
    rotation_mode: str = "QUATERNION"
    roll_seed: int = 0


def _rz(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _affine(lin, loc=(0.0, 0.0, 0.0)):
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = lin, loc
    return out


def mixamo() -> Convention:
    """An FBX-imported Mixamo rig: data in centimetres, Y up, facing +z in data axes; the
    object rotated 90° about X with scale 0.01, so that it faces −y; under an empty turned
    by 30° about z and moved; fingers and a head-top leaf."""
    data = 100.0 * _rx(-90.0) @ _rz(-90.0)  # body → data: forward +x → +z, up +z → +y
    obj = _affine(0.01 * _rx(90.0))
    parent = _affine(_rz(30.0), (0.4, -0.3, 0.0))
    extra = (
        ("mixamorig:RightHandIndex1", "mixamorig:RightHand", (0.08, -0.02, 0.0)),
        ("mixamorig:RightHandIndex2", "mixamorig:RightHandIndex1", (0.03, 0.0, 0.0)),
        ("mixamorig:LeftHandIndex1", "mixamorig:LeftHand", (0.08, 0.02, 0.0)),
        ("mixamorig:HeadTop_End", "mixamorig:Head", (0.0, 0.0, 0.18)),
    )
    return Convention("mixamo", data, obj, parent, extra, roll_seed=1)


def ue5() -> Convention:
    """A UE5 mannequin as exported from Unreal: centimetres, z up, facing +y, under a parent
    empty scaled 0.01 and turned by −20°; a root bone, five spine and two neck bones
    (spine_02, spine_04 and neck_02 between mapped ones), twist bones."""
    return Convention(
        "ue5",
        data=100.0 * _rz(90.0),
        object_matrix=_affine(np.eye(3), (-50.0, 80.0, 0.0)),
        parent_matrix=_affine(0.01 * _rz(-20.0), (0.2, 0.1, 0.0)),
        extra=(
            ("upperarm_twist_01_r", "upperarm_r", (0.0, -0.1, 0.0)),
            ("thigh_twist_01_l", "thigh_l", (0.0, 0.0, -0.15)),
            ("index_01_l", "hand_l", (0.08, 0.0, 0.0)),
        ),
        between=(("spine_02", 1, 2), ("spine_04", 2, 3), ("neck_02", 4, 5)),
        root="root",
        roll_seed=2,
    )


def smpl() -> Convention:
    """An SMPL-X body: metres, z up, facing −y, Euler XYZ rotations, a jaw bone."""
    return Convention(
        "smpl",
        data=_rz(-90.0),
        object_matrix=_affine(_rz(15.0), (1.0, 1.0, 0.0)),
        extra=(("jaw", "head", (0.05, 0.0, 0.02)), ("left_index1", "left_wrist", (0.08, 0, 0))),
        rotation_mode="XYZ",
        roll_seed=3,
    )


CONVENTIONS = {"mixamo": mixamo, "ue5": ue5, "smpl": smpl}


def placed(convention: Convention, spot) -> Convention:
    """The convention without its parent (folded into the object), its object turned to face
    +x and moved to ``spot`` (x, y) m: for scenes of several rigs."""
    lin = np.array(convention.object_matrix)[:3, :3]
    if convention.parent_matrix is not None:
        lin = np.array(convention.parent_matrix)[:3, :3] @ lin
    facing = lin @ convention.data
    facing = facing / np.linalg.norm(facing, axis=0)
    convention.parent_matrix = None
    convention.object_matrix = _affine(facing.T @ lin, (spot[0], spot[1], 0.0))
    return convention


def build(name: str, convention: Convention, joints: np.ndarray, bones: list[str] | None = None):
    """An armature object ``name`` of ``convention`` whose mapped bone heads sit at
    ``joints`` (22, 3) (body axes, before the object transform); returns the object."""
    names = bones or preset_bones(convention.preset)
    data_of = convention.data
    heads = {n: joints[j] for j, n in enumerate(names)}
    parents = {n: (names[PARENTS[j]] if PARENTS[j] >= 0 else convention.root)
               for j, n in enumerate(names)}  # fmt: skip
    for bone, a, b in convention.between:
        heads[bone] = 0.5 * (joints[a] + joints[b])
        parents[bone] = names[a]
        child = names[b]
        parents[child] = bone
    if convention.root:
        heads[convention.root] = np.zeros(3)
        parents[convention.root] = None
    for bone, parent, offset in convention.extra:
        heads[bone] = heads[parent] + np.asarray(offset, dtype=np.float64)
        parents[bone] = parent
    children = {n: [c for c, p in parents.items() if p == n] for n in heads}
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    bpy.context.collection.objects.link(obj)
    if convention.parent_matrix is not None:
        empty = bpy.data.objects.new(f"{name}.parent", None)
        bpy.context.collection.objects.link(empty)
        empty.matrix_basis = convention.parent_matrix.T.tolist()
        obj.parent = empty
    obj.matrix_basis = convention.object_matrix.T.tolist()
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    rng = np.random.default_rng(convention.roll_seed)
    edit = arm.edit_bones
    for bone in _parents_first(parents):
        e = edit.new(bone)
        kids = [c for c in children[bone] if np.linalg.norm(heads[c] - heads[bone]) > 1e-3]
        if kids:
            tail = heads[kids[0]]
        else:
            up = heads[bone] - heads[parents[bone]] if parents[bone] else np.array([0, 0, 0.1])
            tail = heads[bone] + 0.08 * up / max(np.linalg.norm(up), 1e-9)
        e.head = tuple(data_of @ heads[bone])
        e.tail = tuple(data_of @ tail)
        e.roll = float(rng.uniform(-math.pi, math.pi))
        e.use_connect = False
        if parents[bone]:
            e.parent = edit[parents[bone]]
    bpy.ops.object.mode_set(mode="OBJECT")
    for bone in obj.pose.bones:
        bone.rotation_mode = convention.rotation_mode
    return obj


def _parents_first(parents: dict) -> list[str]:
    order, done = [], set()
    while len(order) < len(parents):
        for bone, parent in parents.items():
            if bone not in done and (parent is None or parent in done):
                order.append(bone)
                done.add(bone)
    return order


def key_rotation(obj, bone_name: str, frames_angles) -> None:
    """Key the bone's rotation (in its rotation mode) at each (frame, (x, y, z) degrees of
    Euler XYZ)."""
    bone = obj.pose.bones[bone_name]
    for frame, angles in frames_angles:
        euler = [math.radians(a) for a in angles]
        if bone.rotation_mode == "QUATERNION":
            from mathutils import Euler

            bone.rotation_quaternion = Euler(euler, "XYZ").to_quaternion()
            bone.keyframe_insert("rotation_quaternion", frame=frame)
        else:
            bone.rotation_euler = euler
            bone.keyframe_insert("rotation_euler", frame=frame)


def idle(obj, bones: list[str], extra: list[str], frames=(1, 30, 60)) -> None:
    """A small idle animation of its own: spine sway, an arm swing, a finger curl."""
    a, b, c = frames
    key_rotation(obj, bones[2], [(a, (0, 0, 0)), (b, (3, 2, 0)), (c, (0, 0, 0))])
    key_rotation(obj, bones[7], [(a, (0, 0, 0)), (b, (0, 6, 4)), (c, (0, 0, 0))])
    for name in extra:
        key_rotation(obj, name, [(a, (0, 0, 0)), (b, (25, 0, 0)), (c, (5, 0, 0))])
