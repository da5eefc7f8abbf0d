"""Restoration features (numpy): oracles for FK and 6-D rotations, invariance of every
network input to where a person stands and which way they face."""

from __future__ import annotations

import numpy as np
import pytest

from ldp_core.kinematics import forward_kinematics as fk_reference
from ldp_core.physics.mapping import pendulum_to_hip, skeleton_to_pendulum
from ldp_core.rotations import matrix_to_6d, sixd_to_matrix
from ldp_core.runtime import restoration_features as rf


def _motion(data_dir):
    from ldp_core.data import load_trials

    trial = load_trials(data_dir, "group", "train")[0]
    return trial.motions[1], np.asarray(trial.positions[1])


def _rz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_sixd_matches_rotations_module():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 6))
    np.testing.assert_allclose(rf.sixd_to_matrix(x), sixd_to_matrix(x), atol=1e-10)
    mats = sixd_to_matrix(x)
    np.testing.assert_allclose(rf.matrix_to_6d(mats), matrix_to_6d(mats), atol=0)
    np.testing.assert_allclose(rf.sixd_to_matrix(rf.matrix_to_6d(mats)), mats, atol=1e-12)


@pytest.mark.data
def test_forward_kinematics_matches_core(data_dir):
    motion, positions = _motion(data_dir)
    t = motion.num_frames
    off = np.broadcast_to(motion.offsets, (t, 22, 3))
    ours = rf.forward_kinematics(off, motion.root_positions, motion.rotations)
    np.testing.assert_allclose(ours, positions, atol=1e-12)
    np.testing.assert_allclose(
        ours, fk_reference(motion.offsets, motion.root_positions, motion.rotations), atol=1e-12
    )
    # Recomputing only the legs on top of stale positions gives the same legs.
    partial = rf.forward_kinematics(
        off, motion.root_positions, motion.rotations, rf.LEG_JOINTS, np.zeros_like(ours)
    )
    np.testing.assert_allclose(partial[:, rf.LOWER_JOINTS], ours[:, rf.LOWER_JOINTS], atol=1e-12)
    assert np.all(partial[:, 1:14] == 0.0)


def _features(motion, positions, yaw: float, shift: np.ndarray):
    """All network inputs of every frame of a motion turned by ``yaw`` and moved by ``shift``."""
    rz = _rz(yaw)
    rotations = np.array(motion.rotations)
    rotations[:, 0] = rz @ rotations[:, 0]
    root = motion.root_positions @ rz.T + shift
    t = motion.num_frames
    off = np.broadcast_to(motion.offsets, (t, 22, 3))
    pos = rf.forward_kinematics(off, root, rotations)
    np.testing.assert_allclose(pos, positions @ rz.T + shift, atol=1e-12)
    pend = skeleton_to_pendulum(pos)
    height = np.full(t, float(pend.cart_height))
    prev = np.maximum(np.arange(t) - 1, 0)
    state = rf.PoseState(rotations, pos, pos[prev], rf.heading(rotations[prev, 0]), off, height)
    cur, nxt = np.arange(t - 1), np.arange(1, t)
    s = rf.PoseState(*(x[cur] for x in state))
    ipm = rf.ipm_features(s, pend.q[cur], pend.rod_length[cur], pend.q[nxt], pend.rod_length[nxt])
    return rf.lower_frame(s), rf.upper_frame(s), ipm, pend


@pytest.mark.data
def test_features_invariant_to_position_and_facing(data_dir):
    motion, positions = _motion(data_dir)
    base = _features(motion, positions, 0.0, np.zeros(3))
    moved = _features(motion, positions, 2.0, np.array([3.0, -7.5, 0.0]))
    assert base[0].shape[1] == rf.LOWER_FRAME_DIM and base[1].shape[1] == rf.UPPER_FRAME_DIM
    assert base[2].shape[1] == rf.IPM_DIM
    for a, b in zip(base[:3], moved[:3], strict=True):
        np.testing.assert_allclose(a, b, atol=1e-9)
    # The IPM hip point is the recorded hip: restoration places the root exactly there.
    pend = base[3]
    hip = pendulum_to_hip(pend.q, pend.rod_length, pend.cart_height)
    np.testing.assert_allclose(hip, positions[:, 0], atol=1e-12)


@pytest.mark.data
def test_recorded_deltas_reproduce_the_next_frame(data_dir):
    """apply_lower / apply_upper with the recorded rotation change rebuild the next pose."""
    motion, positions = _motion(data_dir)
    t = motion.num_frames
    off = np.broadcast_to(motion.offsets, (t, 22, 3))
    prev = np.maximum(np.arange(t) - 1, 0)
    height = np.full(t, 0.08)
    full = rf.PoseState(
        motion.rotations,
        positions,
        positions[prev],
        rf.heading(motion.rotations[prev, 0]),
        off,
        height,
    )
    cur, nxt = np.arange(t - 1), np.arange(1, t)
    state = rf.PoseState(*(x[cur] for x in full))
    after = state._replace(rotations=motion.rotations[nxt])
    hd = rf.heading(state.rotations[:, 0])
    low_delta = rf.lower_rotations_6d(after, hd) - rf.lower_rotations_6d(state, hd)
    mid = rf.apply_lower(state, low_delta, positions[nxt, 0])
    np.testing.assert_allclose(
        mid.positions[:, rf.LOWER_JOINTS], positions[nxt][:, rf.LOWER_JOINTS], atol=1e-9
    )
    up_delta = rf.upper_rotations_6d(after) - rf.upper_rotations_6d(state)
    new = rf.apply_upper(mid, rf.upper_rotations_6d(state), up_delta)
    np.testing.assert_allclose(new.positions, positions[nxt], atol=1e-9)
    np.testing.assert_allclose(new.rotations, motion.rotations[nxt], atol=1e-9)


def _toy_networks(seed: int = 0) -> rf.Networks:
    """Fixed random linear maps of the four networks' inputs (bounded by tanh)."""
    rng = np.random.default_rng(seed)
    low_in, up_in, ipm_in = rf.LOWER_FRAME_DIM, rf.UPPER_FRAME_DIM, rf.IPM_DIM
    w = {k: rng.normal(scale=0.05, size=s) for k, s in {
        "zl": (low_in + ipm_in, 4), "dl": (4 + low_in, rf.LOWER_OUT_DIM),
        "zu": (up_in + low_in + ipm_in, 4), "du": (4 + up_in + low_in, rf.UPPER_OUT_DIM),
    }.items()}  # fmt: skip

    def linear(key, *parts):
        return np.tanh(np.concatenate(parts, axis=-1) @ w[key])

    return rf.Networks(
        lambda low, ipm: linear("zl", low, ipm),
        lambda z, low: 0.1 * linear("dl", z, low),
        lambda up, low_next, ipm: linear("zu", up, low_next, ipm),
        lambda z, up, low_next: 0.1 * linear("du", z, up, low_next),
    )


def test_step_features_carry_what_the_next_step_would_compute():
    """``step_features`` hands the next step the new state's heading and lower features,
    and ``pendulum_frames`` of a whole trajectory gives each frame's points: restoring with
    both is bit for bit the frame-by-frame ``restoration_step``."""
    from ldp_core.scene import default_pose, place_pose

    poses = [
        place_pose(default_pose(), yaw, (0.7 * k, -0.3 * k)) for k, yaw in enumerate((0, 35, -120))
    ]
    roots, rotations = [np.stack([m.root_positions[0] for m in poses]),
                        np.stack([m.rotations[0] for m in poses])]  # fmt: skip
    state = rf.initial_state(
        np.stack([m.offsets for m in poses]), roots, rotations, np.full(3, 0.08)
    )
    t = np.arange(40)[None, :] / 60.0
    q = np.zeros((3, 40, 4))
    q[..., 0] = 0.8 * t + np.arange(3)[:, None]
    q[..., 1] = 0.1 * np.sin(5 * t)
    q[..., 2] = 0.05 + 0.2 * np.sin(3 * t)
    q[..., 3] = -0.1 * np.sin(4 * t)
    rod = 0.95 + 0.02 * np.cos(6 * t) + np.zeros((3, 1))
    nets = _toy_networks()
    path = rf.pendulum_frames(q, rod, state.cart_height[:, None])
    reference, carried = state, state
    hd, low = rf.heading(state.rotations[:, 0]), rf.lower_frame(state)
    for k in range(39):
        reference = rf.restoration_step(
            reference, q[:, k], rod[:, k], q[:, k + 1], rod[:, k + 1], nets
        )
        now, nxt = (rf.PendulumFrame(*(x[:, i] for x in path)) for i in (k, k + 1))
        carried, hd, low = rf.step_features(carried, hd, low, now, nxt, nets)
        assert rf.heading(carried.rotations[:, 0]).tobytes() == hd.tobytes()
        assert rf.lower_frame(carried).tobytes() == low.tobytes()
        for a, b in zip(reference, carried, strict=True):
            assert np.asarray(a).tobytes() == np.asarray(b).tobytes()
    assert np.abs(reference.positions - state.positions).max() > 0.3  # it did move
