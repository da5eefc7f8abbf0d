"""Blend Back: once the character is at rest, its own animation takes over again, moved on
the floor to where the reaction left it (position and heading); Clear Bake removes it all."""

from __future__ import annotations

import bpy
import numpy as np

from . import rigs
from .helpers import data_rows
from .test_retarget import PUSH, _state

START, END, BACK = 20, 300, 12


def _heading(joints) -> float:
    """Azimuth rad of the body's forward axis: left from the right hip to the left hip,
    made level with the up axis (ankles to neck); forward = left × up."""
    up = joints[4] - 0.5 * (joints[16] + joints[20])
    up /= np.linalg.norm(up)
    left = joints[18] - joints[14]
    left -= (left @ up) * up
    forward = np.cross(left, up)
    return float(np.arctan2(forward[1], forward[0]))


def moved(user, k, reaction):
    """``user`` joints ``(F, 22, 3)`` turned about the user's hip at index ``k`` by the heading
    change to ``reaction`` ``(22, 3)`` and moved onto the reaction's hip, on the floor."""
    yaw = _heading(reaction) - _heading(user[k])
    c, s = np.cos(yaw), np.sin(yaw)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    pivot, target = user[k, 0] * [1, 1, 0], reaction[0] * [1, 1, 0]
    return (user - pivot) @ turn.T + target, yaw


def _hero():
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, END
    scene.ldp.blend_in_frames = 0
    bones = rigs.preset_bones("smpl")
    hero = rigs.build("Hero", rigs.smpl(), rigs.body_joints(1.7))
    rigs.idle(hero, bones, [], frames=(1, 120, 240))
    # The idle also turns the body by 30° about the vertical (the pelvis points up: its y)
    # after the push, so it faces elsewhere than the reaction when the hero is at rest.
    rigs.key_rotation(hero, bones[0], [(1, (0, 0, 0)), (START, (0, 0, 0)), (240, (0, 30, 0))])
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
    # After the blend: the user's own animation (the idle), turned and moved to where the
    # reaction left the character.
    expected, yaw = moved(user, k, held[k])
    assert abs(np.degrees(yaw)) > 10.0, np.degrees(yaw)  # the heading is carried over too
    assert np.linalg.norm(held[k, 0, :2] - user[k, 0, :2]) > 0.05, "the push moves the hero"
    np.testing.assert_allclose(got[k + BACK :], expected[k + BACK :], atol=2e-4)
    assert np.abs(np.diff(user[k + BACK :], axis=0)).max() > 1e-5, "the idle plays on"
    # In between, no jump: each frame moves at most as far as the two poses it blends apart.
    step = np.linalg.norm(np.diff(got[k : k + BACK + 1], axis=0), axis=-1).max()
    gap = np.linalg.norm(held[k : k + BACK + 1] - expected[k : k + BACK + 1], axis=-1).max()
    assert step < gap / BACK * 1.5 + 2e-3, (step, gap, np.degrees(yaw))
    # Clear Bake gives the file back as it was.
    assert bpy.ops.ldp.clear_bake() == {"FINISHED"}
    bpy.context.scene.ldp.blend_back_frames = 0
    after = data_rows()
    extra = [r for r in after if r not in before]
    assert extra == [] and len(after) == len(before), str(extra)[:800]
