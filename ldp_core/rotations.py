"""Rotation representations used by the BVH files and the restoration networks (numpy only).

* Euler angles follow the FZJ BVH channels ``Zrotation Yrotation Xrotation``: an angle
  array ``(..., 3)`` is ordered ``[z, y, x]`` in **degrees** and the local rotation is
  ``R = Rz(z) · Ry(y) · Rx(x)`` (intrinsic, applied in the listed order).
* Rotation matrices are ``(..., 3, 3)`` and act on column vectors.
* The 6-D representation (Zhou et al. 2019) is the first two columns of ``R``
  flattened as ``[col0, col1]`` -> ``(..., 6)``.

All functions are vectorised over any leading batch shape.
"""

from __future__ import annotations

import numpy as np

from . import numerics as _det
from .errors import SceneError

#: Below this |cos(y)| the z and x axes are (numerically) aligned: gimbal lock.
_GIMBAL_EPS = 1e-9


def _check_last(arr: np.ndarray, shape: tuple[int, ...], what: str) -> np.ndarray:
    arr = np.asarray(arr, dtype=np.float64)
    if arr.ndim < len(shape) or arr.shape[-len(shape) :] != shape:
        expected = "(..., " + ", ".join(str(s) for s in shape) + ")"
        raise SceneError(f"{what}: expected shape {expected}, got {arr.shape}")
    return arr


def euler_zyx_deg_to_matrix(angles_deg: np.ndarray) -> np.ndarray:
    """Euler angles ``(..., 3)`` ordered ``[z, y, x]`` (degrees) -> ``Rz·Ry·Rx`` ``(..., 3, 3)``."""
    angles = np.deg2rad(_check_last(angles_deg, (3,), "Euler angles"))
    cz, cy, cx = _det.cos(angles[..., 0]), _det.cos(angles[..., 1]), _det.cos(angles[..., 2])
    sz, sy, sx = _det.sin(angles[..., 0]), _det.sin(angles[..., 1]), _det.sin(angles[..., 2])
    out = np.empty(angles.shape[:-1] + (3, 3))
    out[..., 0, 0] = cz * cy
    out[..., 0, 1] = cz * sy * sx - sz * cx
    out[..., 0, 2] = cz * sy * cx + sz * sx
    out[..., 1, 0] = sz * cy
    out[..., 1, 1] = sz * sy * sx + cz * cx
    out[..., 1, 2] = sz * sy * cx - cz * sx
    out[..., 2, 0] = -sy
    out[..., 2, 1] = cy * sx
    out[..., 2, 2] = cy * cx
    return out


def matrix_to_euler_zyx_deg(matrix: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` -> Euler angles ``[z, y, x]`` in degrees ``(..., 3)``.

    Inverse of :func:`euler_zyx_deg_to_matrix` with ``y`` in [-90°, 90°] and ``z, x`` in
    (-180°, 180°]. At gimbal lock (``y = ±90°``) only ``z ∓ x`` is defined; ``x`` is then set
    to 0 and ``z`` carries the whole rotation about the vertical, so the returned angles
    still reproduce ``matrix``.
    """
    r = _check_last(matrix, (3, 3), "rotation matrices")
    cos_y = np.hypot(r[..., 0, 0], r[..., 1, 0])
    y = _det.arctan2(-r[..., 2, 0], cos_y)
    regular = cos_y > _GIMBAL_EPS
    z = np.where(
        regular, _det.arctan2(r[..., 1, 0], r[..., 0, 0]), _det.arctan2(-r[..., 0, 1], r[..., 1, 1])
    )
    x = np.where(regular, _det.arctan2(r[..., 2, 1], r[..., 2, 2]), 0.0)
    return np.rad2deg(np.stack([z, y, x], axis=-1))


def matrix_to_6d(matrix: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` -> 6-D representation ``[col0, col1]`` ``(..., 6)``."""
    r = _check_last(matrix, (3, 3), "rotation matrices")
    return np.concatenate([r[..., :, 0], r[..., :, 1]], axis=-1)


def sixd_to_matrix(sixd: np.ndarray) -> np.ndarray:
    """6-D representation ``(..., 6)`` -> rotation matrices ``(..., 3, 3)`` by Gram–Schmidt.

    The first column is ``a1 / |a1|``, the second the normalised part of ``a2`` orthogonal to
    it, the third their cross product (so ``det R = +1``). Raises ``SceneError`` when the two
    input vectors are (nearly) zero or parallel, where no rotation is defined.
    """
    x = _check_last(sixd, (6,), "6-D rotations")
    a1, a2 = x[..., 0:3], x[..., 3:6]
    n1 = np.linalg.norm(a1, axis=-1, keepdims=True)
    if np.any(n1 < 1e-12):
        raise SceneError("6-D rotations: the first column vector is zero, no rotation defined")
    b1 = a1 / n1
    a2_orth = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    n2 = np.linalg.norm(a2_orth, axis=-1, keepdims=True)
    if np.any(n2 < 1e-12):
        raise SceneError("6-D rotations: the two column vectors are parallel, no rotation defined")
    b2 = a2_orth / n2
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-1)


def matrix_to_quaternion(matrix: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) → unit quaternions (..., 4) ``[w, x, y, z]``, w ≥ 0."""
    m = _check_last(matrix, (3, 3), "matrix_to_quaternion")
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cand = np.stack(
        [
            np.stack(
                [
                    1 + trace,
                    m[..., 2, 1] - m[..., 1, 2],
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 1, 0] - m[..., 0, 1],
                ],
                axis=-1,
            ),  # fmt: skip
            np.stack(
                [
                    m[..., 2, 1] - m[..., 1, 2],
                    1 + 2 * m[..., 0, 0] - trace,
                    m[..., 0, 1] + m[..., 1, 0],
                    m[..., 0, 2] + m[..., 2, 0],
                ],
                axis=-1,
            ),  # fmt: skip
            np.stack(
                [
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 0, 1] + m[..., 1, 0],
                    1 + 2 * m[..., 1, 1] - trace,
                    m[..., 1, 2] + m[..., 2, 1],
                ],
                axis=-1,
            ),  # fmt: skip
            np.stack(
                [
                    m[..., 1, 0] - m[..., 0, 1],
                    m[..., 0, 2] + m[..., 2, 0],
                    m[..., 1, 2] + m[..., 2, 1],
                    1 + 2 * m[..., 2, 2] - trace,
                ],
                axis=-1,
            ),  # fmt: skip
        ],
        axis=-2,
    )  # (..., 4 candidates, 4); candidate k is 4·q_k·q, best conditioned where |q_k| is largest
    diag = np.stack([trace, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], axis=-1)
    best = np.argmax(diag, axis=-1)
    q = np.take_along_axis(cand, best[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def quaternion_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) ``[w, x, y, z]`` → rotation matrices (..., 3, 3)."""
    q = _check_last(quat, (4,), "quaternion_to_matrix")
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def interpolate_rotations(r0: np.ndarray, r1: np.ndarray, weight) -> np.ndarray:
    """Spherical interpolation between rotation matrices (..., 3, 3); weight (...) in [0, 1]
    (0 gives r0, 1 gives r1)."""
    q0, q1 = matrix_to_quaternion(r0), matrix_to_quaternion(r1)
    w = np.asarray(weight, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.clip(np.abs(dot), 0.0, 1.0)
    angle = np.arccos(dot)
    small = angle < 1e-6
    sin_a = np.where(small, 1.0, np.sin(angle))
    a = np.where(small, 1 - w, np.sin((1 - w) * angle) / sin_a)
    b = np.where(small, w, np.sin(w * angle) / sin_a)
    return quaternion_to_matrix(a * q0 + b * q1)
