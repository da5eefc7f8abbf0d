"""Forward kinematics of the 22-joint FZJ skeleton (numpy only).

Units: metres; world frame +z up, people face +x. Joint order and parents are
``ldp_core.skeleton.PARENTS``. A joint's global transform is
``parent_global · translate(offset [+ root position for the root]) · R_local``, so

* ``p_root = offset_root + root_position`` and ``G_root = R_root``;
* ``p_j = p_parent + G_parent · offset_j`` and ``G_j = G_parent · R_j``.

Everything is vectorised over frames and batch axes; only the 22 joints are looped over.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .errors import SceneError, SkeletonMismatchError
from .skeleton import NUM_JOINTS, PARENTS

if TYPE_CHECKING:
    from .bvh import Motion


def _check_rotations(rotations: np.ndarray) -> np.ndarray:
    rot = np.asarray(rotations, dtype=np.float64)
    if rot.ndim < 3 or rot.shape[-3:] != (NUM_JOINTS, 3, 3):
        raise SceneError(f"rotations: expected shape (..., T, 22, 3, 3), got {rot.shape}")
    return rot


def global_rotations(rotations: np.ndarray) -> np.ndarray:
    """World rotation of every joint: local ``(..., 22, 3, 3)`` -> global, same shape."""
    rot = _check_rotations(rotations)
    out = np.empty_like(rot)
    for j, parent in enumerate(PARENTS):
        out[..., j, :, :] = (
            rot[..., j, :, :] if parent < 0 else out[..., parent, :, :] @ rot[..., j, :, :]
        )
    return out


def forward_kinematics(
    offsets: np.ndarray, root_positions: np.ndarray, rotations: np.ndarray
) -> np.ndarray:
    """World joint positions from a skeleton and its motion.

    offsets: ``(22, 3)`` or ``(N, 22, 3)`` bone offsets in the parent frame (m);
    root_positions: ``(..., T, 3)`` root translation (m); rotations: ``(..., T, 22, 3, 3)``
    local rotations. With ``(N, 22, 3)`` offsets the leading batch axis of the motion is N.
    Returns ``(..., T, 22, 3)`` world positions (m).
    """
    off = np.asarray(offsets, dtype=np.float64)
    root = np.asarray(root_positions, dtype=np.float64)
    rot = _check_rotations(rotations)
    if off.ndim not in (2, 3) or off.shape[-2:] != (NUM_JOINTS, 3):
        raise SkeletonMismatchError(
            f"offsets: expected shape (22, 3) or (N, 22, 3) for the 22-joint FZJ skeleton, "
            f"got {off.shape}"
        )
    if root.ndim < 2 or root.shape[-1] != 3 or root.shape[:-1] != rot.shape[:-3]:
        raise SceneError(
            f"root_positions: expected shape {rot.shape[:-3] + (3,)} to match rotations "
            f"{rot.shape}, got {root.shape}"
        )
    if off.ndim == 3 and (rot.ndim < 5 or rot.shape[-5] not in (off.shape[0], 1)):
        raise SceneError(
            f"offsets for {off.shape[0]} people need rotations of shape (N, T, 22, 3, 3), "
            f"got {rot.shape}"
        )
    # Insert the frame axis so per-person offsets broadcast over T.
    off_t = off[None] if off.ndim == 2 else off[:, None]
    glob = global_rotations(rot)
    pos = np.empty(rot.shape[:-2] + (3,))
    for j, parent in enumerate(PARENTS):
        if parent < 0:
            pos[..., j, :] = root + off_t[..., j, :]
        else:
            bone = glob[..., parent, :, :] @ off_t[..., j, :, None]
            pos[..., j, :] = pos[..., parent, :] + bone[..., 0]
    return pos


def motion_positions(motion: Motion) -> np.ndarray:
    """World joint positions ``(T, 22, 3)`` (m) of one ``Motion``."""
    return forward_kinematics(motion.offsets, motion.root_positions, motion.rotations)


def segment_distances(a0, a1, b0, b1) -> np.ndarray:
    """Smallest distance (...) m between 3-D segments a0–a1 and b0–b1 (arrays (..., 3))."""
    a0, a1, b0, b1 = (np.asarray(x, dtype=np.float64) for x in (a0, a1, b0, b1))
    u, v, w0 = a1 - a0, b1 - b0, a0 - b0
    a = np.sum(u * u, -1)
    b = np.sum(u * v, -1)
    c = np.sum(v * v, -1)
    d = np.sum(u * w0, -1)
    e = np.sum(v * w0, -1)
    den = a * c - b * b
    eps = 1e-12
    # closest point parameters, clamped (Ericson, Real-Time Collision Detection, 5.1.9)
    s_line = np.clip((b * e - c * d) / np.maximum(den, eps), 0.0, 1.0)
    s_point = np.where(a > eps, np.clip(-d / np.maximum(a, eps), 0.0, 1.0), 0.0)
    s = np.where((den > eps) & (c > eps), s_line, np.where(c > eps, 0.0, s_point))
    t = np.where(c > eps, (b * s + e) / np.maximum(c, eps), 0.0)
    t_clamped = np.clip(t, 0.0, 1.0)
    s = np.where(
        t != t_clamped,
        np.where(a > eps, np.clip((b * t_clamped - d) / np.maximum(a, eps), 0.0, 1.0), 0.0),
        s,
    )
    diff = (a0 + s[..., None] * u) - (b0 + t_clamped[..., None] * v)
    return np.linalg.norm(diff, axis=-1)
