"""Bad scene input fails at the public boundary with a ``SceneError`` that names the problem.

The boundaries: ``skeleton_to_pendulum`` (joint positions), ``batch_trials`` (a trial's
positions, masses and push rows) and ``LDPTrialPredictor.predict``, which goes through
``batch_trials`` before any network runs. Other bad input is covered where it is read:
another BVH hierarchy in ``test_bvh.py``, a missing data folder in ``test_data.py``.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from ldp_core.errors import LDPError, SceneError
from ldp_core.physics.inputs import batch_trials
from ldp_core.physics.mapping import skeleton_to_pendulum
from ldp_core.runtime.predictor import LDPTrialPredictor
from ldp_core.skeleton import ANKLES, HIP, check_masses

from ._synthetic import synthetic_trial


def _trial(people: int = 2, frames: int = 5, **changes):
    trial = synthetic_trial(np.random.default_rng(4), people=people, frames=frames)
    return dataclasses.replace(trial, **changes) if changes else trial


def _with_value(trial, index, value):
    positions = np.array(trial.positions)
    positions[index] = value
    return dataclasses.replace(trial, positions=positions)


@pytest.fixture(autouse=True)
def _numpy_warnings_are_errors():
    """A bad input must be caught before numpy warns about it deep inside the physics."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        yield


def test_valid_trial_passes_and_matches_the_mapping():
    trial = _trial()
    batch = batch_trials([trial])
    pend = skeleton_to_pendulum(trial.positions)
    np.testing.assert_array_equal(batch.inputs.q0[0], pend.q[:, 0])
    np.testing.assert_array_equal(batch.inputs.mass[0], trial.masses)


def test_nan_pose_in_skeleton_to_pendulum_names_the_index():
    positions = np.array(_trial().positions)
    positions[1, 2, 5, 0] = np.nan
    with pytest.raises(SceneError, match=r"skeleton_to_pendulum: .*NaN.*\(1, 2, 5, 0\)"):
        skeleton_to_pendulum(positions)


def test_single_pose_in_skeleton_to_pendulum_asks_for_a_sequence():
    with pytest.raises(SceneError, match=r"sequence \(\.\.\., T, 22, 3\), got \(22, 3\)"):
        skeleton_to_pendulum(np.zeros((22, 3)))


def test_wrong_joint_count_in_skeleton_to_pendulum_gives_the_shape():
    with pytest.raises(SceneError, match=r"\(\.\.\., 22, 3\), got \(4, 21, 3\)"):
        skeleton_to_pendulum(np.zeros((4, 21, 3)))


@pytest.mark.parametrize(("value", "word"), [(np.nan, "NaN"), (np.inf, "inf"), (-np.inf, "inf")])
def test_non_finite_pose_in_batch_trials_names_trial_person_frame_and_joint(value, word):
    trial = _with_value(_trial(), (1, 3, 13, 2), value)
    with pytest.raises(SceneError) as info:
        batch_trials([_trial(), trial])
    message = str(info.value)
    assert message.startswith(f"trial {trial.name}: {word} in the pose")
    assert "person 1 at frame 3, joint 13 (joint_13) z" in message
    assert "1 non-finite values in all" in message


def test_nan_in_a_later_frame_is_caught_too():
    trial = _with_value(_trial(frames=6), (0, 5, HIP), np.nan)
    with pytest.raises(SceneError, match="NaN in the pose of person 0 at frame 5, joint 0"):
        batch_trials([trial])


@pytest.mark.parametrize("bad", [0.0, -70.0, np.nan, np.inf])
def test_non_positive_or_non_finite_mass_names_the_person(bad):
    trial = _trial(people=3, masses=np.array([70.0, 80.0, bad]))
    with pytest.raises(SceneError) as info:
        batch_trials([trial])
    message = str(info.value)
    assert message.startswith(f"trial {trial.name}: masses:")
    assert "mass must be finite and > 0 kg" in message
    assert f"person 2 has {bad}" in message


def test_mass_count_must_match_the_people():
    trial = _trial(people=2, masses=np.array([70.0]))
    with pytest.raises(SceneError, match=r"masses: expected 2 values \(one per person\), got 1"):
        batch_trials([trial])


def test_check_masses_rejects_non_numbers_and_other_shapes():
    with pytest.raises(SceneError, match="expected numbers"):
        check_masses(["heavy"])
    with pytest.raises(SceneError, match=r"1-D array .* shape \(2, 2\)"):
        check_masses(np.ones((2, 2)))
    np.testing.assert_array_equal(check_masses(70), [70.0])


def test_non_finite_push_row_is_named():
    push = np.zeros((3, 4))
    push[1, 2] = np.nan
    trial = _trial(push=push)
    with pytest.raises(SceneError, match=r"push row 1 is not finite: \[0\.0, 0\.0, nan, 0\.0\]"):
        batch_trials([trial])
    with pytest.raises(SceneError, match=r"push rows of shape \(D, 4\), got \(3, 3\)"):
        batch_trials([_trial(push=np.zeros((3, 3)))])


def test_positions_that_do_not_match_the_people_are_named():
    trial = _trial(people=2)
    with pytest.raises(SceneError, match=r"shape \(N=2, T, 22, 3\), got \(1, 5, 22, 3\)"):
        batch_trials([dataclasses.replace(trial, positions=trial.positions[:1])])


def test_hip_at_the_ankles_is_not_a_standing_pose():
    trial = _trial()
    positions = np.array(trial.positions)
    positions[1, 0, HIP] = 0.5 * (positions[1, 0, ANKLES[0]] + positions[1, 0, ANKLES[1]])
    with pytest.raises(SceneError, match="person 1 at frame 0 .*rod length 0"):
        batch_trials([dataclasses.replace(trial, positions=positions)])


def test_no_trials_is_a_scene_error():
    with pytest.raises(SceneError, match="at least one trial"):
        batch_trials([])


class _NetworksMustNotRun:
    """Stands in for the ONNX forces and restorer: any use of them fails the test."""

    def __getattr__(self, name):
        raise AssertionError(f"network used ({name}) although the input was invalid")


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"masses": np.array([70.0, -1.0])}, ("masses", "person 1 has -1.0")),
        ({"masses": np.array([np.nan, 70.0])}, ("masses", "person 0 has nan")),
    ],
)
def test_predictor_rejects_bad_scenes_before_running_networks(change, words):
    predictor = LDPTrialPredictor.__new__(LDPTrialPredictor)
    predictor.manifest = {"physics": {"group": {}}, "friction_mu": 1.0}
    predictor.forces = predictor.restorer = _NetworksMustNotRun()
    with pytest.raises(SceneError) as info:
        predictor.predict(_trial(**change))
    assert isinstance(info.value, LDPError)
    assert all(word in str(info.value) for word in words)


def test_predictor_rejects_a_nan_pose_before_running_networks():
    predictor = LDPTrialPredictor.__new__(LDPTrialPredictor)
    predictor.manifest = {"physics": {"group": {}}, "friction_mu": 1.0}
    predictor.forces = predictor.restorer = _NetworksMustNotRun()
    trial = _with_value(_trial(), (0, 0, 7, 1), np.nan)
    with pytest.raises(SceneError, match="NaN in the pose of person 0 at frame 0, joint 7"):
        predictor.predict(trial)


@pytest.mark.data
@pytest.mark.parametrize("scenario", ["single", "group"])
def test_every_recorded_trial_passes_the_checks(data_dir, scenario):
    from ldp_core.data import load_trials

    trials = load_trials(data_dir, scenario)
    batch = batch_trials(trials)
    assert np.all(np.isfinite(batch.q_true))
    assert batch.inputs.mass.shape[0] == len(trials)
