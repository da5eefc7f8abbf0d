"""Pushes stored on the scene (``Scene.ldp.pushes``): adding one, turning one into the scene
file's push entry, and what the viewport arrow shows.

Frames: a push stores Blender frames; scene frame k is Blender frame ``frame_start + k``.
Forces N, heights m, directions degrees (world azimuth, 0 = +x, 90 = +y).
"""

from __future__ import annotations

import math

import numpy as np

from ldp_core.errors import SceneError

#: Drawn arrow length per preset, m (the arrow shows direction and a rough strength).
PRESET_ARROW_M = {"weak": 0.45, "medium": 0.65, "strong": 0.9}
ARROW_M_PER_N = 0.0015
ARROW_RANGE_M = (0.25, 1.5)
#: How long a new push lasts unless given, s: 12 frames at 60 fps. A preset is a force level
#: held for the push's duration, so a push of so many frames at 24 fps would carry 2.5× the
#: impulse of the same frames at 60 fps.
DEFAULT_PUSH_S = 0.2


def default_duration(fps: float) -> int:
    """Frames ``DEFAULT_PUSH_S`` lasts at ``fps`` (at least 1)."""
    return max(1, round(DEFAULT_PUSH_S * fps))


def view_direction_deg(rotation) -> float:
    """The push direction (world azimuth, degrees) a 3D view points along: the horizontal
    part of its forward axis plus its up axis (``rotation``: the view's rotation, a
    ``mathutils.Quaternion`` or 3×3 matrix). Looking level, that is the forward axis;
    looking straight down (the top view, whose forward axis has no horizontal part) it is
    the screen's up; every tilt in between turns smoothly from one to the other."""
    matrix = np.asarray(rotation.to_matrix() if hasattr(rotation, "to_matrix") else rotation,
                        dtype=np.float64)  # fmt: skip
    forward, up = matrix @ np.array([0.0, 0.0, -1.0]), matrix @ np.array([0.0, 1.0, 0.0])
    along = forward + up
    return math.degrees(math.atan2(along[1], along[0]))


def add_push(settings, target, **values):
    """Append a push on ``target`` to ``settings.pushes`` with the given property values;
    it becomes the active push. Raises ``SceneError`` when ``target`` is not a character."""
    if target is None or target.type != "ARMATURE" or not target.ldp.is_character:
        name = "nothing" if target is None else f"'{target.name}'"
        raise SceneError(f"select an LDP character to push (the active object is {name})")
    push = settings.pushes.add()
    push.name = f"Push {len(settings.pushes)}"
    push.target = target
    for key, value in values.items():
        setattr(push, key, value)
    settings.active_push_index = len(settings.pushes) - 1
    return push


def retime(push, fps: float) -> bool:
    """Convert a push set at another frame rate to ``fps`` (start and duration keep their
    times in seconds, rounded to whole frames); returns whether it changed."""
    if push.fps <= 0 or abs(push.fps - fps) <= 1e-3:
        push.fps = fps
        return False
    ratio = fps / push.fps
    push.start_frame = round(push.start_frame * ratio)
    if push.kind != "GENERALIZED":
        push.duration_frames = max(1, round(push.duration_frames * ratio))
    push.fps = fps
    return True


def scene_entry(
    push, index: int, frame_start: int, frame_end: int, names: set[str], fps: float, origin=None
) -> dict:
    """The scene-file entry of ``push`` (scene frames counted from Blender frame ``origin``,
    default ``frame_start``), checked against the frame range ``[frame_start, frame_end]``,
    the character ``names`` and the frame rate ``fps`` the push was set at; raises
    ``SceneError``."""
    label = f"push '{push.name}' (#{index + 1})"
    if push.fps > 0 and abs(push.fps - fps) > 1e-3:
        raise SceneError(
            f"{label}: it was set at {push.fps:g} fps but the scene now runs at {fps:g} fps, so "
            f"its start and duration (frames) would mean other times; press Retime Pushes "
            f"(LDP panel) to convert them, or set the push again"
        )
    origin = frame_start if origin is None else origin
    if push.target is None or push.target.name not in names:
        found = "none" if push.target is None else f"'{push.target.name}', not an LDP character"
        raise SceneError(f"{label}: its character must be an LDP character, found {found}")
    last = push.start_frame + (push.duration_frames - 1 if push.kind != "GENERALIZED" else 0)
    if push.start_frame < frame_start or last > frame_end:
        raise SceneError(
            f"{label}: frames {push.start_frame}–{last} lie outside the frame range "
            f"{frame_start}–{frame_end}"
        )
    entry = {"person": push.target.name, "start_frame": push.start_frame - origin}
    if push.kind == "GENERALIZED":
        if not len(push.rows):
            raise SceneError(f"{label}: a generalized push needs at least one force row")
        entry["generalized"] = [list(row.value) for row in push.rows]
        return entry
    entry["duration_frames"] = push.duration_frames
    entry["height_m"] = push.height_m
    if push.kind == "VECTOR":
        entry["force_N"] = list(push.force_N)
    else:
        entry["preset"] = push.preset
        entry["direction_deg"] = push.direction_deg
    return entry


def is_active(push, frame: int) -> bool:
    """Whether ``push`` acts at Blender ``frame`` (generalized rows are 60 Hz steps)."""
    if push.kind == "GENERALIZED":
        return push.start_frame <= frame < push.start_frame + max(len(push.rows), 1)
    return push.start_frame <= frame < push.start_frame + push.duration_frames


def arrow_spec(push) -> tuple[np.ndarray, float, float]:
    """Direction ``(3,)`` (not normalised), drawn length m and contact height m of ``push``."""
    if push.kind == "VECTOR":
        force = np.array(push.force_N, dtype=np.float64)
    elif push.kind == "PRESET":
        angle = math.radians(push.direction_deg)
        force = np.array([math.cos(angle), math.sin(angle), 0.0])
        return force, PRESET_ARROW_M[push.preset], push.height_m
    else:
        first = push.rows[0].value if len(push.rows) else (0.0, 0.0, 0.0, 0.0)
        force = np.array([first[0], first[1], 0.0])
    length = float(np.clip(ARROW_M_PER_N * np.linalg.norm(force), *ARROW_RANGE_M))
    return force, length, push.height_m
