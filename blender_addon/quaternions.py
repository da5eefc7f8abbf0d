"""Rotation matrices to Blender quaternions (numpy only, no bpy).

Blender stores a quaternion as ``(w, x, y, z)``. Matrices act on column vectors.
"""

from __future__ import annotations

import numpy as np


def matrix_to_quaternion(matrix: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` -> unit quaternions ``(..., 4)`` as ``(w, x, y, z)``.

    Shepperd's method: the largest of the four squared components is taken from the
    diagonal, the others from off-diagonal sums, so no branch loses precision.
    """
    m = np.asarray(matrix, dtype=np.float64)
    if m.ndim < 2 or m.shape[-2:] != (3, 3):
        raise ValueError(f"rotation matrices: expected shape (..., 3, 3), got {m.shape}")
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    squares = np.stack(
        [1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22],
        axis=-1,
    )
    big = np.argmax(squares, axis=-1)
    root = np.sqrt(np.maximum(np.take_along_axis(squares, big[..., None], -1)[..., 0], 1e-300))
    half, inv = 0.5 * root, 0.5 / root
    candidates = np.stack(
        [
            np.stack([half, (m21 - m12) * inv, (m02 - m20) * inv, (m10 - m01) * inv], -1),
            np.stack([(m21 - m12) * inv, half, (m01 + m10) * inv, (m02 + m20) * inv], -1),
            np.stack([(m02 - m20) * inv, (m01 + m10) * inv, half, (m12 + m21) * inv], -1),
            np.stack([(m10 - m01) * inv, (m02 + m20) * inv, (m12 + m21) * inv, half], -1),
        ],
        axis=-2,
    )
    quat = np.take_along_axis(candidates, big[..., None, None], -2)[..., 0, :]
    return quat / np.linalg.norm(quat, axis=-1, keepdims=True)


def make_continuous(quats: np.ndarray, axis: int = 0) -> np.ndarray:
    """Flip signs along ``axis`` (time) so that neighbouring quaternions have dot >= 0.

    ``q`` and ``-q`` are the same rotation; without this, interpolation between keys can
    take the long way round. quats: ``(T, ..., 4)`` for ``axis=0``.
    """
    q = np.moveaxis(np.asarray(quats, dtype=np.float64), axis, 0).copy()
    if q.shape[0] > 1:
        dots = np.sum(q[1:] * q[:-1], axis=-1)
        signs = np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=0)
        q[1:] *= signs[..., None]
    return np.moveaxis(q, 0, axis)
