"""Creating characters: a 22-joint rig with a skinned mannequin from a one-frame Motion, or
an FZJ BVH file through Blender's own importer.

Units: metres, +z up. A rig's rest pose is the Motion's bone offsets with no rotation (the
FZJ rest pose: standing, facing +x), its root head at the object origin, which is placed at
the Motion's hip; the Motion's frame is then set as the static pose (``adapter.apply_pose``).
Bones are named ``joint_0 … joint_21`` and point at their first child; leaf bones continue
their parent bone's direction.
"""

from __future__ import annotations

import bpy
import numpy as np

from ldp_core.bvh import Motion, read_bvh
from ldp_core.skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS

from . import adapter

LEAF_LENGTH_M = 0.06
#: Mannequin segments: (parent joint, child joint, radius m); skinned to the parent's bone.
SEGMENTS = (
    (0, 1, 0.13), (1, 2, 0.13), (2, 3, 0.14), (3, 4, 0.12), (4, 5, 0.05),
    (3, 6, 0.05), (6, 7, 0.05), (7, 8, 0.045), (8, 9, 0.04),
    (3, 10, 0.05), (10, 11, 0.05), (11, 12, 0.045), (12, 13, 0.04),
    (0, 14, 0.09), (14, 15, 0.075), (15, 16, 0.055), (16, 17, 0.04),
    (0, 18, 0.09), (18, 19, 0.075), (19, 20, 0.055), (20, 21, 0.04),
)  # fmt: skip
#: Mannequin spheres: (joint, radius m, lift along +z in the rest pose m).
SPHERES = ((5, 0.1, 0.05), (9, 0.045, 0.0), (13, 0.045, 0.0))
_SIDES = 10


def rest_heads(offsets: np.ndarray) -> np.ndarray:
    """Rest joint positions ``(22, 3)`` in object space from bone offsets ``(22, 3)`` m, the
    root at the object origin (as in the FZJ files, whose root OFFSET is zero: Blender's BVH
    exporter then writes files that ``ldp_core.bvh.read_bvh`` reads back exactly)."""
    heads = np.zeros((NUM_JOINTS, 3))
    for j, parent in enumerate(PARENTS):
        if parent >= 0:
            heads[j] = heads[parent] + offsets[j]
    return heads


def _tails(heads: np.ndarray) -> np.ndarray:
    tails = np.empty_like(heads)
    for j in range(NUM_JOINTS):
        children = [c for c, p in enumerate(PARENTS) if p == j]
        if children and np.linalg.norm(heads[children[0]] - heads[j]) > 1e-3:
            tails[j] = heads[children[0]]
            continue
        along = heads[j] - heads[PARENTS[j]] if PARENTS[j] >= 0 else np.array([0.0, 0.0, 1.0])
        norm = np.linalg.norm(along)
        direction = along / norm if norm > 1e-6 else np.array([0.0, 0.0, 1.0])
        tails[j] = heads[j] + LEAF_LENGTH_M * direction
    return tails


def _tube(a: np.ndarray, b: np.ndarray, radius: float, start: int):
    axis = b - a
    axis = axis / max(np.linalg.norm(axis), 1e-9)
    helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    angles = np.linspace(0.0, 2 * np.pi, _SIDES, endpoint=False)
    ring = radius * (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v)
    verts = np.concatenate([a + ring, b + ring, [a, b]])
    faces = []
    for i in range(_SIDES):
        k = (i + 1) % _SIDES
        faces.append((start + i, start + k, start + _SIDES + k, start + _SIDES + i))
        faces.append((start + 2 * _SIDES, start + k, start + i))
        faces.append((start + 2 * _SIDES + 1, start + _SIDES + i, start + _SIDES + k))
    return verts, faces


def _sphere(center: np.ndarray, radius: float, start: int):
    rings, sides = 6, _SIDES
    theta = np.linspace(0.0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    body = np.stack(
        [
            np.outer(np.sin(theta), np.cos(phi)),
            np.outer(np.sin(theta), np.sin(phi)),
            np.outer(np.cos(theta), np.ones(sides)),
        ],
        axis=-1,
    ).reshape(-1, 3)
    verts = center + radius * np.concatenate([[[0, 0, 1]], body, [[0, 0, -1]]])
    top, bottom = start, start + 1 + (rings - 1) * sides
    faces = []
    for i in range(sides):
        k = (i + 1) % sides
        faces.append((top, start + 1 + k, start + 1 + i))
        last = start + 1 + (rings - 2) * sides
        faces.append((bottom, last + i, last + k))
        for r in range(rings - 2):
            row, nxt = start + 1 + r * sides, start + 1 + (r + 1) * sides
            faces.append((row + i, row + k, nxt + k, nxt + i))
    return verts, faces


def mannequin_geometry(heads: np.ndarray):
    """Vertices ``(V, 3)``, faces, and per joint the vertex indices skinned to its bone."""
    verts, faces, groups = [], [], {j: [] for j in range(NUM_JOINTS)}
    count = 0
    pieces = [(p, _tube(heads[p], heads[c], r, 0)) for p, c, r in SEGMENTS]
    pieces += [(j, _sphere(heads[j] + [0, 0, lift], r, 0)) for j, r, lift in SPHERES]
    for joint, (v, f) in pieces:
        verts.append(v)
        faces.extend(tuple(i + count for i in face) for face in f)
        groups[joint].extend(range(count, count + len(v)))
        count += len(v)
    return np.concatenate(verts), faces, groups


def _ensure_object_mode(context) -> None:
    if context.mode != "OBJECT" and context.active_object is not None:
        bpy.ops.object.mode_set(mode="OBJECT")


def build_character(context, name: str, motion: Motion, mass_kg: float):
    """A new LDP character named ``name`` (armature + skinned mannequin) in the active
    collection, posed at frame 0 of the world ``motion``; returns the armature object."""
    _ensure_object_mode(context)
    heads = rest_heads(motion.offsets)
    tails = _tails(heads)
    posed = motion.root_positions[0] + motion.offsets[0]
    origin = np.array([posed[0], posed[1], posed[2] - heads[0, 2]])
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    obj.location = origin
    context.collection.objects.link(obj)
    context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    edit = arm.edit_bones
    for j, joint in enumerate(JOINT_NAMES):
        bone = edit.new(joint)
        bone.head, bone.tail, bone.roll = heads[j], tails[j], 0.0
        bone.use_connect = False
        if PARENTS[j] >= 0:
            bone.parent = edit[JOINT_NAMES[PARENTS[j]]]
    bpy.ops.object.mode_set(mode="OBJECT")
    _add_mannequin(context, obj, heads)
    obj.ldp.is_character = True
    obj.ldp.mass_kg = mass_kg
    context.view_layer.update()
    adapter.apply_pose(obj, motion)
    return obj


def _add_mannequin(context, arm_obj, heads: np.ndarray) -> None:
    verts, faces, groups = mannequin_geometry(heads)
    mesh = bpy.data.meshes.new(f"{arm_obj.name}.body")
    mesh.from_pydata(verts.tolist(), [], faces)
    mesh.update()
    body = bpy.data.objects.new(f"{arm_obj.name}.body", mesh)
    context.collection.objects.link(body)
    body.parent = arm_obj
    for j, indices in groups.items():
        group = body.vertex_groups.new(name=JOINT_NAMES[j])
        if indices:
            group.add(indices, 1.0, "REPLACE")
    body.modifiers.new("Armature", "ARMATURE").object = arm_obj


def import_fzj_bvh(context, filepath: str, mass_kg: float):
    """Import an FZJ BVH file (mm, Z-up, 22 joints) with Blender's importer as a character.

    The file is checked with ``ldp_core.bvh.read_bvh`` first (``SkeletonMismatchError`` /
    ``DataError``), so a wrong file changes nothing. The scene's frame rate becomes the
    file's, exactly (``fps_base`` 1). Returns the armature object.
    """
    motion = read_bvh(filepath)
    _ensure_object_mode(context)
    bpy.ops.import_anim.bvh(
        filepath=str(filepath),
        global_scale=0.001,
        axis_forward="Y",
        axis_up="Z",
        rotate_mode="NATIVE",
        update_scene_fps=True,
        update_scene_duration=True,
    )
    obj = context.view_layer.objects.active
    render = context.scene.render
    render.fps, render.fps_base = round(1.0 / motion.frame_time), 1.0
    obj.ldp.is_character = True
    obj.ldp.mass_kg = mass_kg
    return obj
