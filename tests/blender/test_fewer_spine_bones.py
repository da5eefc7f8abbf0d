"""Rigs with fewer spine bones than the LDP skeleton's three (spine_1 … spine_3 between the
hips and the neck): a Mixamo rig from FBX with one spine bone, a UE5 mannequin with two (and
an unmapped bone between them). The spine joints they lack stay empty in the map; the bake
places them between the mapped joints, and a spine bone that stands for several segments
points along the predicted chord of those segments. Compared, as in ``test_retarget``, with
the same push baked onto the add-on's own rig made from the rig's pose at the push."""

from __future__ import annotations

import json

import bpy
import numpy as np
import pytest

from . import rigs
from .helpers import assert_bake_refused, data_rows
from .test_retarget import CHILD, FRAMES, START, _direction_deg, _push, _reference, _scene, _state

#: case: (convention, (height, legs, arms, arm lift), spine bones deleted, the merged bone,
#: the mapped bone above it, its joint k and the next mapped joint u, mass kg, the bounds on
#: the merged bone's angle to the chord (deg) and on the joints' distance (m)). The swing
#: onto the chord matters: without it the first two are 1.4° and 1.5° off, joints 8.7 and
#: 6.0 mm. Without spine_1 the hip stands for hip → spine_1 and keeps the hip joint's
#: rotation (the legs hang from it), so its chord follows only roughly (3.7°, 1.4 cm).
CASES = {
    "one spine bone (Mixamo FBX)": (
        rigs.mixamo, (1.80, 1.0, 1.0, 80.0), ("mixamorig:Spine1", "mixamorig:Spine2"),
        "mixamorig:Spine", "mixamorig:Neck", 1, 4, 80.0, 0.5, 0.005,
    ),
    "two spine bones (UE5)": (
        rigs.ue5, (1.72, 1.08, 0.95, 35.0), ("spine_04", "spine_05"),
        "spine_03", "neck_01", 2, 4, 70.0, 0.5, 0.005,
    ),
    "no spine_1 (Mixamo FBX)": (
        rigs.mixamo, (1.75, 1.0, 1.0, 80.0), ("mixamorig:Spine",),
        "mixamorig:Hips", "mixamorig:Spine1", 0, 2, 75.0, 5.0, 0.02,
    ),
}  # fmt: skip


def _merged(name, convention, body, remove, carrier, upper):
    """The rig of ``convention`` with the spine bones ``remove`` deleted (their children go to
    the deleted bone's parent) and ``carrier`` stretched to ``upper``'s head, as one merged
    bone; its bone names with ``""`` for the joints it no longer has."""
    bones = rigs.preset_bones(convention.preset)
    obj = rigs.build(name, convention, rigs.body_joints(*body))
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    edit = obj.data.edit_bones
    for bone in remove:
        edit.remove(edit[bone])
    edit[carrier].tail = edit[upper].head
    bpy.ops.object.mode_set(mode="OBJECT")
    for bone in remove:  # the test's rig really lost them, and the hierarchy closed up
        assert bone not in obj.data.bones
    assert obj.data.bones[upper].parent.name == carrier
    return obj, [b if b in obj.data.bones else "" for b in bones]


def _idle(obj, carrier, arm, extra):
    rigs.key_rotation(obj, carrier, [(1, (0, 0, 0)), (30, (3, 2, 0)), (60, (0, 0, 0))])
    rigs.key_rotation(obj, arm, [(1, (0, 0, 0)), (30, (0, 6, 4)), (60, (0, 0, 0))])
    for name in extra:
        rigs.key_rotation(obj, name, [(1, (0, 0, 0)), (30, (25, 0, 0)), (60, (5, 0, 0))])


def test_spine_fill_places_missing_joints_at_the_fzj_proportions(fresh):
    from ldp_core.scene import default_pose

    retarget, bone_maps = fresh.retarget, fresh.bone_maps
    lengths = np.linalg.norm(default_pose().offsets[1:5], axis=1)
    np.testing.assert_allclose(retarget._SPINE_LENGTHS, lengths, atol=1e-8)
    mapped = [True] * 22
    mapped[2] = mapped[3] = False
    fill = retarget.spine_fill(mapped)
    assert sorted(fill) == [2, 3] and {a for a, _, _ in fill.values()} == {1}
    np.testing.assert_allclose(fill[2][2], lengths[1] / lengths[1:4].sum())
    np.testing.assert_allclose(fill[3][2], lengths[1:3].sum() / lengths[1:4].sum())
    heads = np.zeros((22, 3))
    heads[4] = (0.0, 0.0, 1.0)
    assert retarget.fill_spine(heads, fill)[3, 2] == pytest.approx(fill[3][2])
    assert bone_maps.required(["spine_2", "spine_3", "r_toe"]) == []
    assert bone_maps.required(["spine_1", "spine_2", "spine_3"]) == [
        "spine_1", "spine_2", "spine_3"]  # fmt: skip


@pytest.mark.parametrize("case", sorted(CASES))
def test_bake_onto_a_rig_with_fewer_spine_bones(fresh, case, tmp_path):
    make, body, remove, carrier, upper, k, u, mass, max_deg, max_m = CASES[case]
    _scene()
    convention = make()
    target, bones = _merged("Hero", convention, body, remove, carrier, upper)
    extra = [name for name, _, _ in convention.extra]
    _idle(target, carrier, bones[7], extra)
    target.ldp.is_character, target.ldp.mass_kg = True, mass
    # Detected, the joints the rig lacks stay empty; exported and imported as JSON as they are.
    bpy.context.view_layer.objects.active = target
    assert bpy.ops.ldp.detect_bone_map() == {"FINISHED"}
    assert [e.bone for e in target.ldp.bone_map] == bones
    path = tmp_path / "map.json"
    assert bpy.ops.ldp.export_bone_map(filepath=str(path)) == {"FINISHED"}
    written = json.loads(path.read_text())["bones"]
    assert [written[key] for key in fresh.bone_maps.JOINT_KEYS] == bones
    assert bpy.ops.ldp.clear_bone_map() == {"FINISHED"}
    assert bpy.ops.ldp.import_bone_map(filepath=str(path)) == {"FINISHED"}
    assert [e.bone for e in target.ldp.bone_map] == bones
    _push(target)
    mapped = [b for b in bones if b]
    index = [j for j, b in enumerate(bones) if b]
    bpy.context.scene.frame_set(1)
    before = data_rows()
    user = _state(target, mapped, FRAMES)
    bpy.context.scene.frame_set(START)
    source = fresh.adapter.read_pose(target, 1.0 / 60.0)
    bpy.context.scene.frame_set(1)

    assert bpy.ops.ldp.bake() == {"FINISHED"}
    heads, rots = _state(target, mapped, FRAMES)
    np.testing.assert_allclose(heads[:START], user[0][:START], atol=1e-5)
    assert bpy.ops.ldp.clear_bake() == {"FINISHED"}
    after = data_rows()
    assert [r for r in after if r not in before] == [] and len(after) == len(before)

    target.ldp.is_character = False
    ref_heads, _ = _reference(fresh, source, mass)
    heads, rots, ref_heads = heads[START - 1 :], rots[START - 1 :], ref_heads[START - 1 :]
    travel = np.linalg.norm(ref_heads[-1, 0, :2] - ref_heads[0, 0, :2])
    assert travel > 0.05, f"{case}: the push should move the character ({travel:.3f} m)"
    hip = np.linalg.norm(heads[:, 0] - ref_heads[:, 0], axis=-1).max()
    assert hip < 0.01, f"{case}: hip path off by {hip:.4f} m"
    # The merged bone (its y axis, head → tail = the next mapped head) along the chord of the
    # predicted joints it stands for, at every frame.
    along = rots[:, mapped.index(carrier), :, 1]
    chord = _direction_deg(along, ref_heads[:, u] - ref_heads[:, k])
    assert chord.max() < max_deg, f"{case}: merged bone off the chord {k}→{u} by {chord.max():.2f}°"
    # Every other mapped segment along the prediction's, the joints near the prediction's.
    for j, c in CHILD.items():
        if bones[j] and bones[c]:
            a, b = index.index(j), index.index(c)
            err = _direction_deg(heads[:, b] - heads[:, a], ref_heads[:, c] - ref_heads[:, j])
            assert err.max() < 5.0, f"{case}: segment {j}→{c} off by {err.max():.2f}°"
    joints = np.linalg.norm(heads - ref_heads[:, index], axis=-1).max(axis=0)
    print(
        f"{case}: hip {hip * 1000:.2f} mm, merged bone {chord.max():.2f}°, joints up to "
        f"{joints.max() * 100:.2f} cm ({dict(zip(index, np.round(joints * 100, 2), strict=True))})"
    )
    assert joints.max() < max_m, f"{case}: joints off by up to {joints.max():.4f} m"


def test_a_map_without_any_spine_bone_is_refused(fresh):
    """One spine bone is needed: a stored map with none, a rig with none, and a bone mapped to
    two spine joints are refused, saying what to map; nothing is changed."""
    _scene()
    make, body, remove, carrier, upper, *_ = CASES["one spine bone (Mixamo FBX)"]
    target, bones = _merged("Hero", make(), body, remove, carrier, upper)
    target.ldp.is_character, target.ldp.mass_kg = True, 75.0
    _push(target)
    bpy.context.view_layer.objects.active = target
    assert bpy.ops.ldp.detect_bone_map() == {"FINISHED"}
    entries = {e.name: e for e in target.ldp.bone_map}
    entries["spine_1"].bone = ""
    assert_bake_refused(
        r"armature 'Hero': its bone map lacks a spine bone "
        r"\(map at least one of spine_1, spine_2, spine_3: the lowest spine "
        r"bone above the hips as spine_1; spine joints left empty are placed "
        r"between the mapped ones\); pick the bones in the LDP panel"
    )
    entries["spine_1"].bone = entries["spine_2"].bone = carrier
    assert_bake_refused(
        r"bone 'mixamorig:Spine' is mapped to two joints "
        r"\(spine_1 and spine_2\); map each bone to one joint \(a rig with "
        r"fewer spine bones leaves the spine joints it lacks empty"
    )
    # A rig without any spine bone: detection finds none and says so.
    bpy.data.objects.remove(target)
    bpy.context.scene.ldp.pushes.clear()
    target, _ = _merged("Stub", make(), body, (*remove, carrier), "mixamorig:Hips", upper)
    target.ldp.is_character = True
    _push(target)
    assert_bake_refused(
        r"armature 'Stub': no bone map fits this rig "
        r"\(closest preset 'mixamo' lacks a spine bone \(map at least one of "
        r"spine_1, spine_2, spine_3.*\); map them in the LDP panel"
    )
