"""The 22-joint FZJ Push skeleton.

Joint order is the BVH file (depth-first) order ``joint_0 … joint_21``:
hip (root) 0; spine 1–3; neck 4; head 5; right arm 6–9 (clavicle, shoulder,
elbow, hand); left arm 10–13; right leg 14–17 (hip, knee, ankle, toe);
left leg 18–21. World frame: metres, +z up, people face +x, 60 Hz.
"""

from __future__ import annotations

import numpy as np

from .errors import SceneError

NUM_JOINTS = 22
JOINT_NAMES: tuple[str, ...] = tuple(f"joint_{i}" for i in range(NUM_JOINTS))
PARENTS: tuple[int, ...] = (
    -1, 0, 1, 2, 3, 4, 3, 6, 7, 8, 3, 10, 11, 12, 0, 14, 15, 16, 0, 18, 19, 20,
)  # fmt: skip
LOWER_BODY: tuple[int, ...] = (0, 14, 15, 16, 17, 18, 19, 20, 21)
UPPER_BODY: tuple[int, ...] = tuple(range(14))
#: The 21 bones as (parent, child) pairs, in child order.
BONES: tuple[tuple[int, int], ...] = tuple((PARENTS[c], c) for c in range(1, NUM_JOINTS))

HIP = 0
NECK = 4
HEAD = 5
HANDS = (9, 13)
ANKLES = (16, 20)
TOES = (17, 21)

FPS = 60
DT = 1.0 / FPS
GRAVITY = 9.81


def check_positions(positions: np.ndarray, what: str = "pose") -> np.ndarray:
    """Validate joint positions ``(..., 22, 3)`` in metres; return them as float64.

    Raises ``SceneError`` naming ``what`` for a wrong shape or non-finite values.
    """
    arr = np.asarray(positions, dtype=np.float64)
    if arr.ndim < 2 or arr.shape[-2:] != (NUM_JOINTS, 3):
        raise SceneError(f"{what}: expected joint positions of shape (..., 22, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise SceneError(
            f"{what}: non-finite value (NaN or inf) at index {tuple(int(i) for i in bad)}"
        )
    return arr


def check_masses(masses, count: int | None = None, what: str = "masses") -> np.ndarray:
    """Validate body masses in kg ``(N,)``: finite and strictly positive; return float64.

    Raises ``SceneError`` naming ``what`` and the first bad person's index.
    """
    try:
        arr = np.atleast_1d(np.asarray(masses, dtype=np.float64))
    except (TypeError, ValueError):
        raise SceneError(f"{what}: expected numbers (kg per person), got {masses!r}") from None
    if arr.ndim != 1:
        raise SceneError(f"{what}: expected a 1-D array of kg per person, got shape {arr.shape}")
    if count is not None and arr.shape[0] != count:
        raise SceneError(f"{what}: expected {count} values (one per person), got {arr.shape[0]}")
    bad = np.flatnonzero(~np.isfinite(arr) | (arr <= 0))
    if bad.size:
        raise SceneError(
            f"{what}: mass must be finite and > 0 kg, person {int(bad[0])} has {arr[bad[0]]} "
            f"(all: {arr.tolist()})"
        )
    return arr
