"""Forward kinematics on the 22-joint skeleton."""

import numpy as np
import pytest

from ldp_core.bvh import read_bvh
from ldp_core.errors import SceneError, SkeletonMismatchError
from ldp_core.kinematics import forward_kinematics, global_rotations, motion_positions
from ldp_core.rotations import euler_zyx_deg_to_matrix
from ldp_core.skeleton import BONES, NUM_JOINTS, PARENTS

from ._synthetic import random_motion, random_offsets


def test_identity_rotations_sum_offsets_along_the_chain():
    rng = np.random.default_rng(0)
    offsets = random_offsets(rng)
    root = np.array([[1.0, 2.0, 3.0]])
    positions = forward_kinematics(offsets, root, np.broadcast_to(np.eye(3), (1, NUM_JOINTS, 3, 3)))
    for j in range(NUM_JOINTS):
        expected = root[0].copy()
        k = j
        while k >= 0:
            expected += offsets[k]
            k = PARENTS[k]
        np.testing.assert_allclose(positions[0, j], expected, atol=1e-12)


def test_root_rotation_turns_the_whole_body():
    offsets = np.zeros((NUM_JOINTS, 3))
    offsets[1] = [0.1, 0.0, 0.0]  # spine bone along +x
    rotations = np.broadcast_to(np.eye(3), (1, NUM_JOINTS, 3, 3)).copy()
    rotations[0, 0] = euler_zyx_deg_to_matrix(np.array([90.0, 0.0, 0.0]))
    positions = forward_kinematics(offsets, np.zeros((1, 3)), rotations)
    np.testing.assert_allclose(positions[0, 1], [0.0, 0.1, 0.0], atol=1e-12)


def test_root_joint_is_root_position_and_bones_keep_their_length():
    motion = random_motion(np.random.default_rng(1), frames=9)
    positions = motion_positions(motion)
    assert positions.shape == (9, NUM_JOINTS, 3)
    np.testing.assert_allclose(positions[:, 0], motion.root_positions, atol=1e-12)
    for parent, child in BONES:
        lengths = np.linalg.norm(positions[:, child] - positions[:, parent], axis=-1)
        np.testing.assert_allclose(lengths, np.linalg.norm(motion.offsets[child]), atol=1e-12)


def test_per_person_offsets_match_one_person_at_a_time():
    rng = np.random.default_rng(2)
    people = [random_motion(rng, frames=5) for _ in range(3)]
    batched = forward_kinematics(
        np.stack([m.offsets for m in people]),
        np.stack([m.root_positions for m in people]),
        np.stack([m.rotations for m in people]),
    )
    assert batched.shape == (3, 5, NUM_JOINTS, 3)
    for n, motion in enumerate(people):
        np.testing.assert_allclose(batched[n], motion_positions(motion), atol=1e-12)


def test_global_rotations_compose_along_parents():
    motion = random_motion(np.random.default_rng(3), frames=4)
    glob = global_rotations(motion.rotations)
    np.testing.assert_allclose(glob[:, 0], motion.rotations[:, 0])
    for j in range(1, NUM_JOINTS):
        np.testing.assert_allclose(
            glob[:, j], glob[:, PARENTS[j]] @ motion.rotations[:, j], atol=1e-12
        )


def test_shape_errors():
    motion = random_motion(np.random.default_rng(4), frames=3)
    with pytest.raises(SkeletonMismatchError, match="22"):
        forward_kinematics(np.zeros((21, 3)), motion.root_positions, motion.rotations)
    with pytest.raises(SceneError, match="root_positions"):
        forward_kinematics(motion.offsets, motion.root_positions[:2], motion.rotations)


@pytest.mark.data
def test_recorded_bone_lengths_are_constant(data_dir):
    motion = read_bvh(data_dir / "single/X08/Tue_02_p_05_m_X-08.bvh")
    positions = motion_positions(motion)
    np.testing.assert_allclose(positions[:, 0], motion.root_positions, atol=1e-12)
    for parent, child in BONES:
        lengths = np.linalg.norm(positions[:, child] - positions[:, parent], axis=-1)
        np.testing.assert_allclose(lengths, np.linalg.norm(motion.offsets[child]), atol=1e-9)
    # Toes stand on the floor (z = 0) within a few cm, the hip is about 1 m up.
    assert 0.0 < positions[0, [17, 21], 2].min() < 0.05
    assert 0.8 < positions[0, 0, 2] < 1.2
