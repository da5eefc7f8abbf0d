"""Foot-contact cleanup on synthetic motions (numpy only, no data folder)."""

from dataclasses import replace

import numpy as np

from ldp_core.bvh import Motion
from ldp_core.kinematics import global_rotations, motion_positions
from ldp_core.metrics import bone_lengths, foot_skate
from ldp_core.rotations import euler_zyx_deg_to_matrix
from ldp_core.runtime.foot_contact import (
    FootContactConfig,
    clean_foot_contacts,
    clean_motion,
    contact_weights,
    detect_contacts,
    rotation_between,
    solve_leg,
    split_contacts,
    split_contacts_exclusive,
)
from ldp_core.skeleton import NUM_JOINTS, TOES

from ._synthetic import random_motion

LEG_JOINTS = (14, 15, 16, 18, 19, 20)


def _offsets() -> np.ndarray:
    off = np.zeros((NUM_JOINTS, 3))
    off[1:6] = [0.0, 0.0, 0.12]  # spine, neck, head upwards
    off[6:14] = [0.0, 0.0, 0.1]
    for hip, side in ((14, -1.0), (18, 1.0)):
        off[hip] = [0.0, 0.1 * side, -0.05]
        off[hip + 1] = [0.0, 0.0, -0.45]
        off[hip + 2] = [0.0, 0.0, -0.42]
        off[hip + 3] = [0.15, 0.0, -0.06]
    return off


def _sliding_motion(frames: int = 30, slide_frames: int = 15, step_m: float = 0.004) -> Motion:
    """Knees bent, the whole body sliding forward ``step_m`` per frame with the toes 1 cm
    above the floor for ``slide_frames`` frames, then lifted 20 cm (no contact)."""
    angles = np.zeros((frames, NUM_JOINTS, 3))
    for hip in (14, 18):
        angles[:, hip, 1] = -20.0
        angles[:, hip + 1, 1] = 40.0
        angles[:, hip + 2, 1] = -20.0
    rot = euler_zyx_deg_to_matrix(angles)
    root = np.zeros((frames, 3))
    root[:, 0] = step_m * np.arange(frames)
    probe = motion_positions(Motion(_offsets(), root, rot))
    root[:, 2] = 0.01 - probe[0, list(TOES), 2].min()
    root[slide_frames:, 2] += 0.2
    return Motion(_offsets(), root, rot)


def test_a_sliding_planted_foot_gets_pinned():
    motion = _sliding_motion()
    before = motion_positions(motion)
    after = motion_positions(clean_motion(motion))
    for toe in TOES:
        drift = np.linalg.norm(after[:15, toe] - after[0, toe], axis=-1).max()
        assert drift < 1e-6, drift
        ankle = after[:15, toe - 1]
        np.testing.assert_allclose(ankle, np.broadcast_to(ankle[0], ankle.shape), atol=1e-6)
    assert foot_skate(after[None]) < 0.05 * foot_skate(before[None])


def test_bone_lengths_root_and_upper_body_unchanged():
    motion = _sliding_motion()
    cleaned = clean_motion(motion)
    np.testing.assert_array_equal(cleaned.root_positions, motion.root_positions)
    np.testing.assert_array_equal(cleaned.offsets, motion.offsets)
    others = [j for j in range(NUM_JOINTS) if j not in LEG_JOINTS]
    np.testing.assert_array_equal(cleaned.rotations[:, others], motion.rotations[:, others])
    before, after = motion_positions(motion), motion_positions(cleaned)
    np.testing.assert_allclose(bone_lengths(after), bone_lengths(before), atol=1e-12)
    np.testing.assert_allclose(after[:, :14], before[:, :14], atol=1e-12)  # hip + upper body
    eye = np.einsum("...ji,...jk->...ik", cleaned.rotations, cleaned.rotations)
    np.testing.assert_allclose(eye, np.broadcast_to(np.eye(3), eye.shape), atol=1e-9)


def test_frames_without_contact_and_frame_0_unchanged():
    motion = _sliding_motion()
    cfg = FootContactConfig()
    cleaned = clean_motion(motion, cfg)
    free = 15 + cfg.blend_frames  # contact ends at 15, blended out over the next frames
    np.testing.assert_array_equal(cleaned.rotations[free:], motion.rotations[free:])
    np.testing.assert_array_equal(cleaned.rotations[0], motion.rotations[0])


def test_no_contact_means_no_change():
    motion = _sliding_motion(slide_frames=0)
    cleaned = clean_motion(motion)
    np.testing.assert_array_equal(cleaned.rotations, motion.rotations)


def test_detection_hysteresis_and_minimum_duration():
    cfg = FootContactConfig(enter_height=2.5, exit_height=3.0, min_frames=3)
    height_cm = np.array([10, 2, 2, 2.8, 2.8, 10, 2, 2, 10, 2.8, 2.8, 2.8, 10])
    toe = np.zeros((len(height_cm), 3))
    toe[:, 2] = height_cm / 100.0
    # 1–4 (enter at 2 cm, stays in at 2.8 cm); 6–7 too short; 9–11 never below 2.5 cm.
    assert detect_contacts(toe, cfg) == [(1, 5)]
    weight, anchor = contact_weights([(3, 6)], 12, blend=2)
    assert weight[0] == 0.0 and np.all(weight[3:6] == 1.0) and np.all(anchor[3:6] == 3)
    assert 0.0 < weight[2] < 1.0 and 0.0 < weight[7] < weight[6] < 1.0 and weight[8] == 0.0


def test_rotation_between_turns_a_into_b():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    a[0], b[0] = [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]  # opposite directions
    rot = rotation_between(a, b)
    turned = (rot @ a[..., None])[..., 0]
    unit_b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    np.testing.assert_allclose(turned / np.linalg.norm(a, axis=-1, keepdims=True), unit_b,
                               atol=1e-9)  # fmt: skip
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-9)


def test_random_motions_stay_finite_with_exact_bones():
    rng = np.random.default_rng(3)
    motions = []
    for _ in range(4):
        m = random_motion(rng, frames=40, max_deg=25.0)
        pos = motion_positions(m)
        root = m.root_positions.copy()
        root[:, 2] -= pos[:, list(TOES), 2].min() - 0.01  # some toes touch the floor
        motions.append(Motion(m.offsets, root, m.rotations))
    for before, after in zip(motions, clean_foot_contacts(motions), strict=True):
        assert np.all(np.isfinite(after.rotations))
        np.testing.assert_array_equal(after.root_positions, before.root_positions)
        np.testing.assert_allclose(
            bone_lengths(motion_positions(after)), bone_lengths(motion_positions(before)),
            atol=1e-12,
        )  # fmt: skip


def test_a_foot_left_far_behind_is_replanted_with_a_lifted_step():
    # 105 frames sliding 0.5 cm/frame = 52 cm: several times the 8 cm re-plant distance
    # (and its steps of 20 frames).
    motion = _sliding_motion(frames=120, slide_frames=105, step_m=0.005)
    cfg = FootContactConfig()
    before = motion_positions(motion)
    after = motion_positions(clean_motion(motion, cfg))
    for toe in TOES:
        contacts = detect_contacts(before[:, toe], cfg)
        segments, steps = split_contacts(contacts, before[:, toe - 1], cfg)
        assert len(steps) >= 2, (contacts, segments, steps)
        for _, end, nxt in steps:
            lift = after[end:nxt, toe, 2] - after[end - 1, toe, 2]
            assert lift.max() > 0.8 * cfg.step_height / 100.0, lift
        for start, stop in segments:  # planted: the toe stands still on every segment
            drift = np.linalg.norm(after[start:stop, toe] - after[start, toe], axis=-1)
            assert drift.max() < 1e-6, drift.max()
        # Never farther behind the restored foot than the re-plant distance (+ one step).
        lag = np.linalg.norm(after[:105, toe, :2] - before[:105, toe, :2], axis=-1)
        assert lag.max() < (cfg.replant_distance + 0.5 * (cfg.step_frames + 1)) / 100.0
    assert foot_skate(after[None]) < 0.05 * foot_skate(before[None])


def test_a_rising_step_moves_across_only_while_half_its_lift_high():
    # step_rise (tried for longer benchmark steps, docs/restoration.md): the toe goes up
    # first and moves across only while it is at least half the step's lift above where it
    # was planted, so a long step does not brush the floor (the sin bell moves it lower).
    motion = _sliding_motion(frames=90, slide_frames=75, step_m=0.005)
    before = motion_positions(motion)
    for rise, brushes in ((0.2, False), (0.0, True)):
        cfg = FootContactConfig(step_frames=16, step_rise=rise)
        after = motion_positions(clean_motion(motion, cfg))
        low_moves = []
        for toe in TOES:
            contacts = detect_contacts(before[:, toe], cfg)
            _, steps = split_contacts(contacts, before[:, toe - 1], cfg)
            assert steps
            for planted, end, nxt in steps:
                lift = after[end - 1 : nxt + 1, toe, 2] - after[planted, toe, 2]
                across = np.linalg.norm(np.diff(after[end - 1 : nxt + 1, toe, :2], axis=0), axis=-1)
                low = np.minimum(lift[1:], lift[:-1]) < 0.5 * cfg.step_height / 100.0 - 1e-9
                low_moves.append(across[low].max(initial=0.0))
        assert (max(low_moves) > 1e-3) == brushes, low_moves


def _air(steps, contacts, frames):
    air = np.ones(frames, dtype=bool)
    for start, stop in contacts:
        air[start:stop] = False
    for _, end, nxt in steps:
        air[end:nxt] = True
    return air


def test_exclusive_steps_keep_one_foot_on_the_ground():
    # Both feet slide together, so each leg alone re-plants both at the same frames.
    motion = _sliding_motion(frames=120, slide_frames=110, step_m=0.005)
    before = motion_positions(motion)
    cfg = FootContactConfig(step_frames=16)
    ankles = [before[:, toe - 1] for toe in TOES]
    contacts = [detect_contacts(before[:, toe], cfg) for toe in TOES]
    alone = [split_contacts(c, a, cfg) for c, a in zip(contacts, ankles, strict=True)]
    air = [_air(st, c, 120) for (_, st), c in zip(alone, contacts, strict=True)]
    # (from frame 110 the synthetic body jumps: both feet up in the motion itself)
    assert (air[0] & air[1])[:110].any()  # the legs on their own: both feet up at once
    ex = replace(cfg, exclusive_steps=True)
    planned = split_contacts_exclusive(contacts, ankles, 120, ex)
    air = [_air(st, c, 120) for (_, st), c in zip(planned, contacts, strict=True)]
    assert not (air[0] & air[1])[:110].any()
    for (segments, steps), c in zip(planned, contacts, strict=True):
        assert len(steps) >= 2
        for _, end, nxt in steps:  # the other foot planted around each step
            assert nxt - end == ex.step_frames
        # Segments and steps tile the contact: planted, in the air, planted again.
        covered = sorted([(a, b) for a, b in segments] + [(e, n) for _, e, n in steps])
        assert covered[0][0] == c[0][0] and covered[-1][1] == c[-1][1]
        assert all(b == a2 for (_, b), (a2, _) in zip(covered, covered[1:], strict=False))
    gap = ex.double_support_frames
    (_, right), (_, left) = planned
    for _, end, nxt in right:
        for _, end2, nxt2 in left:
            assert nxt + gap <= end2 or nxt2 + gap <= end, (right, left)
    # The cleaned motion keeps it: never both toes lifted 3 cm at once.
    after = motion_positions(clean_motion(motion, ex))
    lifted = after[:110, list(TOES), 2] - after[0, list(TOES), 2] > 0.03
    assert lifted.any()
    assert not (lifted[:, 0] & lifted[:, 1]).any()


def test_replanting_off_holds_the_foot_for_the_whole_contact():
    motion = _sliding_motion(frames=60, slide_frames=45, step_m=0.005)
    cfg = FootContactConfig(replant_distance=float("inf"))
    after = motion_positions(clean_motion(motion, cfg))
    for toe in TOES:
        drift = np.linalg.norm(after[:44, toe] - after[0, toe], axis=-1)
        assert drift.max() < 1e-6, drift.max()


def test_a_foot_sliding_under_the_floor_is_planted_on_it():
    # Toes 3 cm under the floor, sliding 3 cm/frame: too fast for an ordinary contact.
    motion = _sliding_motion(frames=40, slide_frames=30, step_m=0.03)
    motion = Motion(motion.offsets, motion.root_positions - [0.0, 0.0, 0.04], motion.rotations)
    before = motion_positions(motion)
    assert before[1:30, list(TOES), 2].max() < 0.0
    plain = FootContactConfig(floor_contacts=False, swing_clearance=0.0)
    off = motion_positions(clean_motion(motion, plain))
    np.testing.assert_array_equal(off, before)  # never strictly in contact: untouched
    after = motion_positions(clean_motion(motion))
    for toe in TOES:
        contacts = detect_contacts(before[:, toe], FootContactConfig())
        segments, _ = split_contacts(contacts, before[:, toe - 1], FootContactConfig())
        for start, stop in segments[1:]:  # planted on the floor, standing still
            assert np.all(after[start:stop, toe, 2] > -1e-6)
            drift = np.linalg.norm(after[start:stop, toe] - after[start, toe], axis=-1)
            assert drift.max() < 1e-6
    assert foot_skate(after[None]) < 0.2 * foot_skate(before[None])


def test_solve_leg_reaches_the_target_with_exact_bones():
    # The leg IK the cleanup and the body stage's steps share: the ankle lands on a
    # reachable target, the toe points at its target, bones keep their lengths.
    motion = _sliding_motion(frames=5, slide_frames=5)
    rot = motion.rotations.copy()
    pos = motion_positions(motion)
    glob = global_rotations(rot)
    idx = np.arange(1, 5)
    leg = (14, 15, 16, 17)
    ankle_t = pos[idx, 16] + [0.12, -0.03, 0.05]
    toe_t = ankle_t + [0.15, 0.0, -0.02]
    solve_leg(rot, pos, glob, leg, idx, ankle_t, toe_t, pos[idx, 15] + [0.3, 0.0, 0.0],
              0.45, 0.42, 1.0)  # fmt: skip
    after = motion_positions(Motion(motion.offsets, motion.root_positions, rot))
    np.testing.assert_allclose(after[idx, 16], ankle_t, atol=1e-9)
    foot = after[idx, 17] - after[idx, 16]
    toe_dir = foot / np.linalg.norm(foot, axis=-1, keepdims=True)
    want = (toe_t - ankle_t) / np.linalg.norm(toe_t - ankle_t, axis=-1, keepdims=True)
    np.testing.assert_allclose(toe_dir, want, atol=1e-9)
    np.testing.assert_allclose(bone_lengths(after), bone_lengths(pos), atol=1e-12)
    np.testing.assert_array_equal(rot[0], motion.rotations[0])  # frames not in idx untouched
    assert np.all(after[idx, 15, 0] > after[idx, 14, 0]), "the knee bends towards the pole"


def test_a_low_swinging_foot_is_lifted_to_the_clearance():
    """Toes 1 cm above the floor moving 3 cm a frame never make a contact (too fast), so
    they skate; with ``swing_clearance`` they are lifted to it (faded in from frame 0 over
    ``clearance_ramp`` frames), the rest of the body untouched; off, nothing changes."""
    motion = _sliding_motion(frames=30, slide_frames=30, step_m=0.03)
    before = motion_positions(motion)
    off = clean_motion(motion, FootContactConfig(swing_clearance=0.0))
    np.testing.assert_array_equal(off.rotations, motion.rotations)
    cfg = FootContactConfig(swing_clearance=3.0, clearance_ramp=3)
    after = motion_positions(clean_motion(motion, cfg))
    for toe in TOES:
        np.testing.assert_allclose(after[5:, toe, 2], 0.03, atol=1e-6)
        assert np.all(np.diff(after[:6, toe, 2]) >= -1e-9)  # fades in, no pop
    np.testing.assert_allclose(after[0], before[0], atol=1e-12)
    np.testing.assert_allclose(after[:, :14], before[:, :14], atol=1e-12)
    assert foot_skate(after[None]) < 0.2 * foot_skate(before[None])
