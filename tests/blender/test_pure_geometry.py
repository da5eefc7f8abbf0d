"""Pure add-on helpers (numpy only, no bpy): the push arrow and matrix → quaternion."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from ldp_core.rotations import euler_zyx_deg_to_matrix

ADDON = Path(__file__).resolve().parents[2] / "blender_addon"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"ldp_addon_{name}", ADDON / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


arrow = _load("arrow")
quaternions = _load("quaternions")


def _quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


@pytest.mark.parametrize("direction", [(1, 0, 0), (0, -3, 0), (1, 1, 0.5), (0, 0, 2)])
def test_arrow_points_at_contact_along_force(direction):
    tip = np.array([0.5, -1.0, 1.3])
    lines = arrow.arrow_lines(tip, direction, 0.8)
    axis = np.asarray(direction, float) / np.linalg.norm(direction)
    assert lines.shape == (10, 3)
    tail, shaft_tip = lines[0], lines[1]
    np.testing.assert_allclose(shaft_tip, tip)
    np.testing.assert_allclose(tip - tail, 0.8 * axis, atol=1e-12)
    barbs = lines[3::2]
    np.testing.assert_allclose(lines[2::2], np.repeat(tip[None], 4, axis=0))
    # Every barb lies behind the tip, at the head's length along the axis, off the axis.
    along = (tip - barbs) @ axis
    np.testing.assert_allclose(along, arrow.HEAD_FRACTION * 0.8, atol=1e-12)
    off = np.linalg.norm((tip - barbs) - along[:, None] * axis, axis=1)
    expected = along * np.tan(np.radians(arrow.HEAD_HALF_ANGLE_DEG))
    np.testing.assert_allclose(off, expected, atol=1e-12)
    # The four barbs span two perpendicular planes through the axis.
    spread = barbs - barbs.mean(axis=0)
    assert abs(spread[0] @ spread[2]) < 1e-12


@pytest.mark.parametrize(
    "tip, direction, length",
    [((0, 0, 0), (0, 0, 0), 1.0), ((0, 0, np.nan), (1, 0, 0), 1.0), ((0, 0, 0), (1, 0, 0), 0.0)],
)
def test_arrow_rejects_degenerate_input(tip, direction, length):
    with pytest.raises(ValueError):
        arrow.arrow_lines(tip, direction, length)


def test_quaternion_round_trip_and_continuity():
    rng = np.random.default_rng(3)
    angles = rng.uniform(-180, 180, size=(400, 3))
    angles[:4] = [[180, 0, 0], [0, 90, 0], [0, 0, 180], [90, 0, 180]]  # near the branch edges
    mats = euler_zyx_deg_to_matrix(angles)
    quats = quaternions.matrix_to_quaternion(mats)
    np.testing.assert_allclose(np.linalg.norm(quats, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(_quat_to_matrix(quats), mats, atol=1e-12)
    # A slow rotation sampled with random sign flips is made continuous (dot >= 0).
    path = euler_zyx_deg_to_matrix(np.stack([np.linspace(0, 720, 200)] * 3, axis=-1))
    raw = quaternions.matrix_to_quaternion(path) * rng.choice([-1.0, 1.0], size=(200, 1))
    smooth = quaternions.make_continuous(raw)
    assert np.all(np.sum(smooth[1:] * smooth[:-1], axis=-1) >= 0)
    np.testing.assert_allclose(_quat_to_matrix(smooth), path, atol=1e-12)
