"""Viewport overlay: an arrow (``gpu`` module) at the contact point of every push that is
active at the current frame. Not registered in background mode (no GPU there)."""

from __future__ import annotations

import bpy

from ldp_core.errors import LDPError

from . import adapter, pushes
from .arrow import arrow_lines

_COLOR = (1.0, 0.35, 0.1, 1.0)
_handle = None


def _segments(scene) -> list:
    settings = scene.ldp
    if not settings.show_arrows:
        return []
    coords = []
    for push in settings.pushes:
        target = push.target
        if target is None or target.type != "ARMATURE":
            continue
        if not pushes.is_active(push, scene.frame_current):
            continue
        direction, length, height = pushes.arrow_spec(push)
        try:
            hip = adapter.hip_position(target)
        except LDPError:
            continue  # no bone map (yet): Bake says so in one line

        try:
            coords.extend(arrow_lines((hip[0], hip[1], height), direction, length).tolist())
        except ValueError:
            continue  # a zero force has no direction to draw
    return coords


def _draw() -> None:
    import gpu
    from gpu_extras.batch import batch_for_shader

    coords = _segments(bpy.context.scene)
    if not coords:
        return
    shader = gpu.shader.from_builtin("UNIFORM_COLOR")
    batch = batch_for_shader(shader, "LINES", {"pos": coords})
    gpu.state.line_width_set(3.0)
    shader.uniform_float("color", _COLOR)
    batch.draw(shader)
    gpu.state.line_width_set(1.0)


def register() -> None:
    global _handle
    if not bpy.app.background:
        _handle = bpy.types.SpaceView3D.draw_handler_add(_draw, (), "WINDOW", "POST_VIEW")


def unregister() -> None:
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None
