"""Bad input to the operators: a clear error naming the problem and the file unchanged."""

from __future__ import annotations

import shutil

import bpy
import pytest

from ldp_core.bvh import read_bvh

from .helpers import REPO, data_rows


def _add(name, at=(0.0, 0.0), mass=75.0):
    bpy.context.scene.cursor.location = (at[0], at[1], 0.0)
    assert bpy.ops.ldp.add_character(name=name, mass_kg=mass) == {"FINISHED"}
    return bpy.context.view_layer.objects.active


def _push(obj, **values):
    with bpy.context.temp_override(active_object=obj, object=obj):
        assert bpy.ops.ldp.add_push(**values) == {"FINISHED"}


def _fails(op, match: str, **kwargs) -> None:
    """``op`` reports an error matching ``match``, returns CANCELLED and changes nothing."""
    before = data_rows()
    with pytest.raises(RuntimeError, match=match):  # bpy.ops turns an ERROR report into this
        op(**kwargs)
    after = data_rows()
    changed = [row for row in after if row not in before]
    assert not changed and len(after) == len(before), f"changed: {str(changed)[:2000]}"


def _other_rig(name: str):
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    bpy.context.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    for i, bone_name in enumerate(("hips", "spine", "head")):
        bone = arm.edit_bones.new(bone_name)
        bone.head, bone.tail = (0, 0, 1 + 0.3 * i), (0, 0, 1.3 + 0.3 * i)
    bpy.ops.object.mode_set(mode="OBJECT")
    obj.ldp.is_character = True
    return obj


def test_other_hierarchy(fresh):
    _add("A")
    _other_rig("Robot")
    _fails(
        bpy.ops.ldp.bake,
        r"armature 'Robot': no bone map fits this rig \(closest preset "
        r"'\w+' lacks \d+ of the 14 joints every rig needs: .*\); map them in the LDP panel",
    )


def test_push_set_at_another_frame_rate(fresh):
    a = _add("A")
    _push(a, start_frame=40, duration_frames=12)
    assert a.ldp.mass_kg == 75.0 and bpy.context.scene.ldp.pushes[0].fps == 60.0
    bpy.context.scene.render.fps = 24  # e.g. an FBX round trip switched the scene to 24 fps
    _fails(bpy.ops.ldp.bake, r"push 'Push 1' \(#1\): it was set at 60 fps but the scene now "
           r"runs at 24 fps.*Retime Pushes")  # fmt: skip
    assert bpy.ops.ldp.retime_pushes() == {"FINISHED"}
    push = bpy.context.scene.ldp.pushes[0]
    assert (push.start_frame, push.duration_frames, push.fps) == (16, 5, 24.0)


def test_push_outside_the_frame_range(fresh):
    a = _add("A")
    _push(a, start_frame=500)
    _fails(bpy.ops.ldp.bake, r"push 'Push 1' \(#1\): frames 500–511 lie outside the frame range")


def test_push_running_past_the_end(fresh):
    a = _add("A")
    _push(a, start_frame=115, duration_frames=12)
    _fails(bpy.ops.ldp.bake, r"frames 115–126 lie outside the frame range 1–120")


def test_two_characters_on_the_same_spot(fresh):
    _add("A", at=(1.0, 1.0))
    _add("B", at=(1.05, 1.0))
    _fails(bpy.ops.ldp.bake, r"'A' and 'B' overlap at frame 0")


def test_push_without_a_character(fresh):
    _fails(bpy.ops.ldp.add_push, r"select an LDP character to push")


def test_no_characters(fresh):
    _fails(bpy.ops.ldp.bake, r"no LDP characters in the scene")


def test_missing_models(fresh, tmp_path):
    a = _add("A")
    _push(a, start_frame=5)
    bpy.context.preferences.addons[fresh.__name__].preferences.model_dir = str(tmp_path)
    _fails(bpy.ops.ldp.bake, r"ldp\.json")


def test_corrupt_models(fresh, tmp_path):
    models = tmp_path / "models"
    shutil.copytree(REPO / "models", models, ignore=shutil.ignore_patterns("fraction_25"))
    target = models / "restore_upper_decoder.onnx"
    data = bytearray(target.read_bytes())
    data[len(data) // 2] ^= 0xFF
    target.write_bytes(bytes(data))
    a = _add("A")
    _push(a, start_frame=5)
    bpy.context.preferences.addons[fresh.__name__].preferences.model_dir = str(models)
    _fails(bpy.ops.ldp.bake, r"restore_upper_decoder")


def test_bvh_with_another_hierarchy(fresh, tmp_path):
    good = (REPO / "ldp_core" / "assets" / "default_body.bvh").read_text()
    bad = tmp_path / "other.bvh"
    bad.write_text(good.replace("JOINT joint_7", "JOINT shoulder", 1))
    with pytest.raises(Exception, match="22-joint FZJ hierarchy"):
        read_bvh(bad)
    _fails(bpy.ops.ldp.import_bvh, r"not the 22-joint FZJ hierarchy", filepath=str(bad))


def test_the_friction_field_keeps_to_the_range_the_physics_is_bounded_in():
    from ldp_core.scene import LIMITS

    settings = bpy.context.scene.ldp
    prop = settings.bl_rna.properties["friction"]
    assert prop.hard_min == pytest.approx(LIMITS.min_friction)
    assert prop.hard_max == pytest.approx(LIMITS.max_friction)
    settings.friction = 1000.0  # typed in: Blender clamps it into the field's range
    assert settings.friction == pytest.approx(LIMITS.max_friction)
