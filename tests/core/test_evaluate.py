"""The evaluation loop: predictor contract, saving, and the frozen baseline of spec §7."""

import subprocess
import sys

import numpy as np
import pytest

from ldp_core.bvh import Motion, read_bvh
from ldp_core.data import load_trials
from ldp_core.errors import ModelError
from ldp_core.evaluate import FrozenPredictor, ReplayPredictor, TrialPredictor, evaluate
from ldp_core.kinematics import motion_positions

from ._synthetic import synthetic_trial


class _Shifted:
    """Moves every person's root by ``shift`` m from frame ``start`` on."""

    def __init__(self, shift, start=1, frames_delta=0, fail_on=None):
        self.shift, self.start, self.frames_delta, self.fail_on = (
            shift,
            start,
            frames_delta,
            fail_on,
        )

    def predict(self, trial):
        if trial.name == self.fail_on:
            raise ModelError(f"cannot predict {trial.name}")
        out = []
        for m in trial.motions:
            root = m.root_positions.copy()
            root[self.start :] += self.shift
            frames = m.num_frames + self.frames_delta
            out.append(Motion(m.offsets, root[:frames], m.rotations[:frames]))
        return out


def test_frozen_predictor_repeats_frame_zero():
    trial = synthetic_trial(np.random.default_rng(0))
    predictor = FrozenPredictor()
    assert isinstance(predictor, TrialPredictor)
    motions = predictor.predict(trial)
    assert len(motions) == trial.num_people
    for motion, true in zip(motions, trial.motions, strict=True):
        assert motion.num_frames == trial.num_frames
        positions = motion_positions(motion)
        np.testing.assert_allclose(positions, np.repeat(positions[:1], trial.num_frames, axis=0))
        np.testing.assert_allclose(positions[0], motion_positions(true)[0])


def test_replay_predictor_returns_the_stored_motions_or_their_transform():
    trial = synthetic_trial(np.random.default_rng(1))
    stored = FrozenPredictor().predict(trial)
    replay = ReplayPredictor({trial.name: stored})
    assert isinstance(replay, TrialPredictor) and replay.predict(trial) is stored
    calls = []
    changed = ReplayPredictor({trial.name: stored}, lambda m: calls.append(m) or m[:1])
    assert changed.predict(trial) == stored[:1] and calls == [stored]
    with pytest.raises(KeyError):
        ReplayPredictor({}).predict(trial)


def test_evaluate_scores_a_known_shift_and_reports_labels():
    rng = np.random.default_rng(1)
    trials = [
        synthetic_trial(rng, name="group/s/0"),
        synthetic_trial(rng, people=3, name="group/s/1"),
    ]
    calls = []
    results = evaluate(trials, _Shifted([0.0, 0.3, 0.4]), progress=lambda *a: calls.append(a))
    assert results["metrics"]["mpjpe"] == pytest.approx(0.5)
    assert results["metrics"]["hip_fde"] == pytest.approx(0.5)
    assert results["metrics"]["mble"] == pytest.approx(0.0, abs=1e-12)
    assert results["metrics"]["sequences"] == 5
    assert results["by_label"]["medium"]["trials"] == 2
    assert calls == [(1, 2, "group/s/0"), (2, 2, "group/s/1")]


def test_predictor_contract_is_checked():
    trial = synthetic_trial(np.random.default_rng(2))
    with pytest.raises(ModelError, match="expected 5 frames"):
        evaluate([trial], _Shifted([0.0, 0.0, 0.0], frames_delta=-1))
    with pytest.raises(ModelError, match="frame 0"):
        evaluate([trial], _Shifted([0.0, 0.0, 0.01], start=0))


def test_predictions_are_written_only_when_every_trial_succeeded(tmp_path):
    rng = np.random.default_rng(3)
    trials = [synthetic_trial(rng, name="group/s/0"), synthetic_trial(rng, name="group/s/1")]
    with pytest.raises(ModelError):
        evaluate(trials, _Shifted([0.1, 0, 0], fail_on="group/s/1"), save_dir=tmp_path / "out")
    assert not (tmp_path / "out").exists()
    evaluate(trials, _Shifted([0.1, 0, 0]), save_dir=tmp_path / "out")
    written = sorted(
        p.relative_to(tmp_path / "out").as_posix() for p in (tmp_path / "out").rglob("*.bvh")
    )
    assert written == sorted(f for t in trials for f in t.files)
    back = read_bvh(tmp_path / "out" / trials[1].files[0])
    expected = (
        trials[1].motions[0].root_positions + np.array([0.1, 0, 0]) * (np.arange(5) >= 1)[:, None]
    )
    np.testing.assert_allclose(back.root_positions, expected, atol=1e-8)


def test_runtime_modules_import_neither_torch_nor_bpy():
    """Every module of ldp_core outside ldp_core.training (the runtime path)."""
    code = (
        "import importlib, pkgutil, sys, ldp_core\n"
        "names = [m.name for m in pkgutil.walk_packages(ldp_core.__path__, 'ldp_core.')\n"
        "         if not m.name.startswith('ldp_core.training')]\n"
        "for name in names: importlib.import_module(name)\n"
        "assert 'ldp_core.runtime.predictor' in sys.modules and len(names) > 15, names\n"
        "bad = {'torch', 'bpy'} & set(sys.modules); assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.data
@pytest.mark.parametrize(
    ("scenario", "mpjpe", "hip_ade", "hip_fde", "gt_fse"),
    [("single", 0.418, 0.412, 0.798, 0.009), ("group", 0.215, 0.199, 0.437, 0.014)],
)
def test_frozen_baseline_reproduces_spec_section_7(
    data_dir, scenario, mpjpe, hip_ade, hip_fde, gt_fse
):
    trials = load_trials(data_dir, scenario, "eval")
    results = evaluate(trials, FrozenPredictor())
    metrics = results["metrics"]
    assert metrics["mpjpe"] == pytest.approx(mpjpe, abs=0.002)
    assert metrics["hip_ade"] == pytest.approx(hip_ade, abs=0.002)
    assert metrics["hip_fde"] == pytest.approx(hip_fde, abs=0.002)
    assert metrics["mble"] == pytest.approx(0.0, abs=1e-9)
    assert metrics["fse"] == 0.0
    assert metrics["fse_ground_truth"] == pytest.approx(gt_fse, abs=0.001)
    assert metrics["person_frames"] == sum(t.num_people * (t.num_frames - 1) for t in trials)
    labelled = [t for t in trials if t.push_label is not None]
    assert sum(r["trials"] for r in results["by_label"].values()) == len(labelled)


def test_each_predictor_class_has_its_own_name():
    """Issue 16: the trial protocol, the trial model and the scene predictor were all
    called ``Predictor``; each has one name now, and no class is called just that."""
    import ldp_core.evaluate as evaluate_module
    import ldp_core.predict as predict_module
    import ldp_core.runtime.predictor as runtime_predictor

    classes = {
        module.__name__: sorted(
            name
            for name, value in vars(module).items()
            if isinstance(value, type) and value.__module__ == module.__name__
            and name.endswith("Predictor")
        )
        for module in (evaluate_module, predict_module, runtime_predictor)
    }  # fmt: skip
    assert classes == {
        "ldp_core.evaluate": ["FrozenPredictor", "ReplayPredictor", "TrialPredictor"],
        "ldp_core.predict": ["ScenePredictor"],
        "ldp_core.runtime.predictor": ["LDPTrialPredictor"],
    }
    assert isinstance(runtime_predictor.LDPTrialPredictor.__new__(
        runtime_predictor.LDPTrialPredictor), TrialPredictor)  # fmt: skip
