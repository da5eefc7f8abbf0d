"""Euler (BVH ZYX degrees) <-> matrix <-> 6-D conversions."""

import numpy as np
import pytest

from ldp_core.errors import SceneError
from ldp_core.rotations import (
    euler_zyx_deg_to_matrix,
    matrix_to_6d,
    matrix_to_euler_zyx_deg,
    sixd_to_matrix,
)


def _axis_matrix(axis: int, deg: float) -> np.ndarray:
    c, s = np.cos(np.deg2rad(deg)), np.sin(np.deg2rad(deg))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(3)
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def _random_angles(rng, shape):
    angles = rng.uniform(-179.0, 179.0, size=shape + (3,))
    angles[..., 1] = rng.uniform(-89.0, 89.0, size=shape)
    return angles


def test_matrix_is_rz_ry_rx_product():
    rng = np.random.default_rng(0)
    for z, y, x in _random_angles(rng, (20,)):
        expected = _axis_matrix(2, z) @ _axis_matrix(1, y) @ _axis_matrix(0, x)
        np.testing.assert_allclose(
            euler_zyx_deg_to_matrix(np.array([z, y, x])), expected, atol=1e-12
        )


def test_euler_round_trip_random_angles():
    rng = np.random.default_rng(1)
    angles = _random_angles(rng, (50, 22))
    matrices = euler_zyx_deg_to_matrix(angles)
    assert matrices.shape == (50, 22, 3, 3)
    np.testing.assert_allclose(matrix_to_euler_zyx_deg(matrices), angles, atol=1e-8)


@pytest.mark.parametrize("y", [90.0, -90.0])
def test_gimbal_lock_still_reproduces_the_matrix(y):
    matrix = euler_zyx_deg_to_matrix(np.array([[30.0, y, 20.0], [-120.0, y, 75.0]]))
    angles = matrix_to_euler_zyx_deg(matrix)
    assert np.all(np.isfinite(angles))
    np.testing.assert_allclose(angles[:, 2], 0.0)
    np.testing.assert_allclose(euler_zyx_deg_to_matrix(angles), matrix, atol=1e-9)


def test_matrices_are_orthonormal_rotations():
    rng = np.random.default_rng(2)
    matrices = euler_zyx_deg_to_matrix(_random_angles(rng, (100,)))
    np.testing.assert_allclose(
        matrices @ np.swapaxes(matrices, -1, -2),
        np.broadcast_to(np.eye(3), matrices.shape),
        atol=1e-12,
    )
    np.testing.assert_allclose(np.linalg.det(matrices), 1.0, atol=1e-12)


def test_6d_layout_and_round_trip():
    rng = np.random.default_rng(3)
    matrices = euler_zyx_deg_to_matrix(_random_angles(rng, (10, 4)))
    sixd = matrix_to_6d(matrices)
    assert sixd.shape == (10, 4, 6)
    np.testing.assert_array_equal(sixd[..., :3], matrices[..., :, 0])
    np.testing.assert_array_equal(sixd[..., 3:], matrices[..., :, 1])
    np.testing.assert_allclose(sixd_to_matrix(sixd), matrices, atol=1e-12)


def test_gram_schmidt_of_arbitrary_vectors_gives_a_rotation():
    rng = np.random.default_rng(4)
    raw = rng.normal(size=(200, 6))
    matrices = sixd_to_matrix(raw)
    np.testing.assert_allclose(
        matrices @ np.swapaxes(matrices, -1, -2),
        np.broadcast_to(np.eye(3), matrices.shape),
        atol=1e-12,
    )
    np.testing.assert_allclose(np.linalg.det(matrices), 1.0, atol=1e-12)
    # The first column keeps the direction of the first input vector.
    unit = raw[:, :3] / np.linalg.norm(raw[:, :3], axis=1, keepdims=True)
    np.testing.assert_allclose(matrices[:, :, 0], unit, atol=1e-12)


def test_bad_shapes_and_degenerate_6d_raise_scene_error():
    with pytest.raises(SceneError, match=r"\(\.\.\., 3\)"):
        euler_zyx_deg_to_matrix(np.zeros((4, 2)))
    with pytest.raises(SceneError, match="3, 3"):
        matrix_to_euler_zyx_deg(np.zeros((3, 4)))
    with pytest.raises(SceneError, match="parallel"):
        sixd_to_matrix(np.array([1.0, 0, 0, 2.0, 0, 0]))
