"""Blend Back: once the character is at rest, its own animation takes over again, displaced
on the floor to where the reaction left it; Clear Bake removes it all."""

from __future__ import annotations

import bpy
import numpy as np

from . import rigs
from .helpers import data_rows
from .test_retarget import PUSH, _state

START, END, BACK = 20, 300, 12


def _hero():
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, END
    scene.ldp.blend_in_frames = 0
    bones = rigs.preset_bones("smpl")
    hero = rigs.build("Hero", rigs.smpl(), rigs.body_joints(1.7))
    rigs.idle(hero, bones, [], frames=(1, 120, 240))
    hero.ldp.is_character, hero.ldp.mass_kg = True, 70.0
    with bpy.context.temp_override(active_object=hero, object=hero):
        assert bpy.ops.ldp.add_push(**dict(PUSH, preset="medium")) == {"FINISHED"}
    return hero, bones


def test_blend_back_into_the_animation_keeping_the_displacement(fresh):
    hero, bones = _hero()
    frames = range(1, END + 1)
    bpy.context.scene.frame_set(1)
    before = data_rows()
    user = _state(hero, bones, frames)[0]
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    held = _state(hero, bones, frames)[0]  # Blend Back off: the reaction holds
    assert hero.ldp.back_frame == 0
    bpy.context.scene.ldp.blend_back_frames = BACK
    assert bpy.ops.ldp.bake() == {"FINISHED"}
    back = hero.ldp.back_frame
    assert START < back < END - BACK, back
    got = _state(hero, bones, frames)[0]
    k = back - 1  # index of Blender frame ``back``
    # Up to the rest frame the reaction, unchanged.
    np.testing.assert_allclose(got[: k + 1], held[: k + 1], atol=1e-5)
    # The displacement: where the reaction left the hip, on the floor.
    shift = held[k, 0] - user[k, 0]
    shift[2] = 0.0
    assert np.linalg.norm(shift) > 0.05, "the push should move the character"
    # After the blend: the user's own animation (the idle), displaced by it.
    np.testing.assert_allclose(got[k + BACK :], user[k + BACK :] + shift, atol=1e-4)
    assert np.abs(np.diff(user[k + BACK :], axis=0)).max() > 1e-5, "the idle plays on"
    # In between, no jump: each frame moves at most as far as the two poses it blends apart.
    step = np.linalg.norm(np.diff(got[k : k + BACK + 1], axis=0), axis=-1).max()
    gap = np.linalg.norm(held[k : k + BACK + 1] - user[k : k + BACK + 1] - shift, axis=-1).max()
    assert step < gap / BACK * 1.5 + 2e-3, (step, gap)
    # Clear Bake gives the file back as it was.
    assert bpy.ops.ldp.clear_bake() == {"FINISHED"}
    bpy.context.scene.ldp.blend_back_frames = 0
    after = data_rows()
    extra = [r for r in after if r not in before]
    assert extra == [] and len(after) == len(before), str(extra)[:800]
