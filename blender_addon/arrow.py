"""Geometry of the viewport push arrow (numpy only, no bpy, so it is testable anywhere).

The arrow ends at the contact point and points along the force: a shaft of ``length`` m
and four barbs forming the head. Units: metres, world axes, +z up.
"""

from __future__ import annotations

import numpy as np

HEAD_FRACTION = 0.25
HEAD_HALF_ANGLE_DEG = 25.0


def arrow_lines(tip, direction, length: float) -> np.ndarray:
    """Line segments ``(10, 3)`` (pairs of points, for a 'LINES' batch) of an arrow whose
    point is ``tip`` ``(3,)`` m, pointing along ``direction`` ``(3,)`` (any length > 0),
    with a shaft of ``length`` m. Raises ``ValueError`` for a zero or non-finite direction,
    a non-finite tip or a length that is not > 0.
    """
    tip = np.asarray(tip, dtype=np.float64)
    direction = np.asarray(direction, dtype=np.float64)
    if tip.shape != (3,) or direction.shape != (3,):
        raise ValueError(f"tip and direction must be (3,), got {tip.shape}, {direction.shape}")
    norm = np.linalg.norm(direction)
    if not (np.all(np.isfinite(tip)) and np.isfinite(norm) and norm > 1e-12):
        raise ValueError(f"arrow needs a finite tip and a non-zero direction, got {direction}")
    if not (np.isfinite(length) and length > 0):
        raise ValueError(f"arrow length must be > 0 m, got {length}")
    axis = direction / norm
    helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    side = np.cross(axis, helper)
    side /= np.linalg.norm(side)
    up = np.cross(side, axis)
    head = HEAD_FRACTION * length
    spread = head * np.tan(np.radians(HEAD_HALF_ANGLE_DEG))
    back = tip - head * axis
    barbs = [back + spread * side, back - spread * side, back + spread * up, back - spread * up]
    points = [tip - length * axis, tip]
    for barb in barbs:
        points.extend([tip, barb])
    return np.array(points)
