"""Helpers of the add-on tests: Blender-evaluated joint positions and a checksum of the
data a bake may change (imports bpy: only for the tests that need it)."""

from __future__ import annotations

import hashlib
import importlib.util
from pathlib import Path

import bpy
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


def load_script(name: str):
    """Import ``scripts/<name>.py`` as a module."""
    spec = importlib.util.spec_from_file_location(name, REPO / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def world_joints(obj, frames) -> np.ndarray:
    """Joint positions ``(len(frames), 22, 3)`` m evaluated by Blender at each frame (the
    current frame is put back)."""
    scene = bpy.context.scene
    current = scene.frame_current
    out = []
    for frame in frames:
        scene.frame_set(frame)
        bones = obj.pose.bones
        out.append([tuple(obj.matrix_world @ bones[f"joint_{j}"].head) for j in range(22)])
    scene.frame_set(current)
    return np.array(out)


def _fcurves(action):
    if "layers" not in action.bl_rna.properties:
        return list(action.fcurves)
    curves = []
    for layer in action.layers:
        for strip in layer.strips:
            for bag in strip.channelbags:
                curves.extend(bag.fcurves)
    return curves


def _value(v):
    if hasattr(v, "__len__") and not isinstance(v, str):
        return [_value(x) for x in v]
    if isinstance(v, float):
        return round(v, 6) + 0.0  # + 0.0: -0.0 becomes 0.0 (the same value, another repr)
    return v if isinstance(v, (int, str, bool, type(None))) else getattr(v, "name", repr(v))


def _props(group) -> list:
    out = []
    for prop in group.bl_rna.properties:
        key = prop.identifier
        if key == "rna_type":
            continue
        value = getattr(group, key)
        if prop.type == "COLLECTION":
            out.append((key, [_props(item) for item in value]))
        elif prop.type == "POINTER" and value is not None and hasattr(value, "bl_rna"):
            out.append((key, getattr(value, "name", None) or _props(value)))
        else:
            out.append((key, _value(value)))
    return out


def data_checksum() -> str:
    """SHA-256 over what a bake could change (``data_rows``)."""
    return hashlib.sha256(repr(data_rows()).encode()).hexdigest()


def data_rows() -> list:
    """Objects, poses, custom properties, actions and their keys, NLA tracks, the scene's
    frame range, rate and LDP settings, as comparable rows (object transforms as stored,
    not the derived world matrices, which Blender may not have evaluated yet)."""
    rows = []
    scene = bpy.context.scene
    rows.append(("scene", scene.frame_start, scene.frame_end, scene.frame_current))
    rows.append(("fps", scene.render.fps, round(scene.render.fps_base, 6), _props(scene.ldp)))
    for name in ("objects", "meshes", "armatures", "actions"):
        rows.append((name, sorted(x.name for x in getattr(bpy.data, name))))
    for obj in sorted(bpy.data.objects, key=lambda o: o.name):
        parent = obj.parent.name if obj.parent else None
        keys = sorted(k for k in obj.keys() if k != "ldp")  # "ldp": storage of obj.ldp
        rows.append((obj.name, parent, _value(list(obj.matrix_basis)), keys))
        rows.append(_props(obj.ldp))
        adt = obj.animation_data
        if adt is not None:
            slot = getattr(adt, "action_slot", None)
            slot = slot.identifier if slot is not None else ""
            rows.append((adt.action.name if adt.action else None, slot))
            for track in adt.nla_tracks:
                rows.append((track.name, track.mute, [s.action.name for s in track.strips]))
        if obj.pose is not None:
            for bone in obj.pose.bones:
                rows.append((bone.name, bone.rotation_mode, _value(bone.location),
                             _value(bone.rotation_quaternion), _value(bone.rotation_euler),
                             _value(bone.scale)))  # fmt: skip
    for action in sorted(bpy.data.actions, key=lambda a: a.name):
        for fc in _fcurves(action):
            co = np.empty(2 * len(fc.keyframe_points), dtype=np.float32)
            fc.keyframe_points.foreach_get("co", co)
            rows.append((action.name, fc.data_path, fc.array_index, hashlib.sha256(co).hexdigest()))
    return rows


def assert_bake_refused(match: str) -> None:
    """The LDP bake of the current scene raises ``RuntimeError`` matching the regex ``match``
    and leaves every data-block row as it was (``data_rows``)."""
    before = data_rows()
    with pytest.raises(RuntimeError, match=match):
        bpy.ops.ldp.bake()
    assert data_rows() == before
