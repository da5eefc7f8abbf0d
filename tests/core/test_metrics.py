"""Spec §7 metrics on hand-computed examples."""

import numpy as np
import pytest

from ldp_core.errors import SceneError
from ldp_core.metrics import MetricAccumulator, bone_lengths, foot_skate
from ldp_core.skeleton import NUM_JOINTS


def _line_pose(frames: int = 3, people: int = 1) -> np.ndarray:
    """Joint j at (j, 0, 100) m: far above the floor so no toe counts as skating."""
    pose = np.zeros((NUM_JOINTS, 3))
    pose[:, 0] = np.arange(NUM_JOINTS)
    pose[:, 2] = 100.0
    return np.broadcast_to(pose, (people, frames, NUM_JOINTS, 3)).copy()


def test_ground_truth_against_itself_scores_zero():
    true = _line_pose() + np.random.default_rng(0).normal(size=(1, 3, NUM_JOINTS, 3))
    acc = MetricAccumulator()
    acc.add(true, true)
    result = acc.result()
    for key in ("mpjpe", "hip_ade", "hip_fde", "mble"):
        assert result[key] == 0.0
    assert result["fse"] == result["fse_ground_truth"]


def test_whole_body_shift_after_frame_zero():
    true = _line_pose(frames=3)
    pred = true.copy()
    pred[:, 1:] += [0.3, 0.4, 0.0]  # 0.5 m everywhere in frames 1 and 2
    pred[:, 0] += 7.0  # frame 0 is not scored
    acc = MetricAccumulator()
    acc.add(pred, true)
    result = acc.result()
    assert result["mpjpe"] == pytest.approx(0.5)
    assert result["hip_ade"] == pytest.approx(0.5)
    assert result["hip_fde"] == pytest.approx(0.5)
    assert result["mble"] == pytest.approx(0.0, abs=1e-12)
    assert (result["trials"], result["sequences"], result["person_frames"]) == (1, 1, 2)


def test_hip_only_error_and_bone_length_error():
    true = _line_pose(frames=2)
    pred = true.copy()
    pred[:, 1, 0, 2] += 1.0  # hip 1 m up at frame 1
    acc = MetricAccumulator()
    acc.add(pred, true)
    result = acc.result()
    assert result["mpjpe"] == pytest.approx(1.0 / 22)
    assert result["hip_ade"] == pytest.approx(1.0)
    # Bones from the hip go to joints 1, 14 and 18 at distances 1, 14 and 18 along x.
    changes = [np.hypot(d, 1.0) - d for d in (1.0, 14.0, 18.0)]
    assert result["mble"] == pytest.approx(sum(changes) / 21)
    lengths = bone_lengths(true[0, 0])
    assert lengths.shape == (21,) and lengths[0] == pytest.approx(1.0)


def test_pooling_is_over_person_frames_not_trial_means():
    acc = MetricAccumulator()
    short = _line_pose(frames=2)  # 1 scored frame, error 1 m
    acc.add(short + [1.0, 0, 0], short)
    long = _line_pose(frames=4, people=2)  # 2 people x 3 scored frames, error 2 m / 4 m
    pred = long.copy()
    pred[0] += [2.0, 0, 0]
    pred[1] += [0, 4.0, 0]
    acc.add(pred, long)
    result = acc.result()
    assert result["mpjpe"] == pytest.approx((1 * 1 + 3 * 2 + 3 * 4) / 7)
    assert result["hip_fde"] == pytest.approx((1 + 2 + 4) / 3)  # per person-sequence
    assert (result["trials"], result["sequences"], result["person_frames"]) == (2, 3, 7)


def _toe_walk(height_cm: float, step_cm: float, frames: int = 3, vertical: bool = False):
    positions = _line_pose(frames=frames)
    for toe in (17, 21):
        positions[0, :, toe, 2] = height_cm / 100
        positions[0, :, toe, 2 if vertical else 0] += np.arange(frames) * step_cm / 100
    return positions


@pytest.mark.parametrize(
    ("height_cm", "weight"),
    [(0.0, 1.0), (1.25, 2 - np.sqrt(2)), (2.0, 2 - 2**0.8), (2.5, 0.0), (4.0, 0.0)],
)
def test_foot_skate_weights(height_cm, weight):
    # Both toes slide 3 cm per frame at a fixed height.
    assert foot_skate(_toe_walk(height_cm, 3.0)) == pytest.approx(3.0 * weight)


def test_foot_skate_ignores_vertical_motion_and_averages_toe_frames():
    assert foot_skate(_toe_walk(0.0, 1.0, vertical=True)) == pytest.approx(0.0, abs=1e-12)
    positions = _toe_walk(0.0, 0.0, frames=3)
    positions[0, 2, 17, 1] += 0.02  # one toe slides 2 cm in the last step, on the floor
    # 4 toe-frames (2 toes x frames 1, 2); one term of 2 cm x weight 1.
    assert foot_skate(positions) == pytest.approx(0.5)
    acc = MetricAccumulator()
    acc.add(_line_pose(frames=3), positions)
    assert acc.result()["fse_ground_truth"] == pytest.approx(0.5)
    assert acc.result()["fse"] == 0.0


def test_shape_errors_are_scene_errors():
    acc = MetricAccumulator()
    with pytest.raises(SceneError, match=r"\(N, T, 22, 3\)"):
        acc.add(np.zeros((3, 22, 3)), np.zeros((3, 22, 3)))
    with pytest.raises(SceneError, match="differ"):
        acc.add(_line_pose(frames=3), _line_pose(frames=4))
    with pytest.raises(SceneError, match="2 frames"):
        foot_skate(_line_pose(frames=1))
    with pytest.raises(SceneError, match="no trials"):
        acc.result()
