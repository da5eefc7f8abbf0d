"""Leave-one-subject-out folds, the IPM validation errors and the seeds script's model sets."""

import importlib.util
import tempfile
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from ldp_core.data import load_trials  # noqa: E402
from ldp_core.errors import DataError  # noqa: E402
from ldp_core.evaluate import evaluate  # noqa: E402
from ldp_core.physics.inputs import batch_trials  # noqa: E402
from ldp_core.runtime.model_set import read_model_set  # noqa: E402
from ldp_core.runtime.predictor import load_predictor  # noqa: E402
from ldp_core.training.ipm_model import IPMNetConfig, IPMNets  # noqa: E402
from ldp_core.training.pipeline import TrainConfig  # noqa: E402
from ldp_core.training.subject_folds import SUBJECTS, subject_fold  # noqa: E402
from ldp_core.training.train_ipm import to_torch, validation_errors  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.data, pytest.mark.torch]


def test_folds_hold_each_subject_out_and_cover_the_data(data_dir):
    trials = load_trials(data_dir, "single", None)
    tested = []
    for subject in SUBJECTS:
        fit, val, test = subject_fold(trials, subject)
        assert {t.setting for t in test} == {subject}
        assert subject not in {t.setting for t in fit + val}
        assert {t.setting for t in fit} == set(SUBJECTS) - {subject}
        assert len(fit) + len(val) + len(test) == len(trials) == 45
        assert not {t.name for t in fit} & {t.name for t in val}
        # every 4th trial of each training subject, from the 2nd, is for validation
        for other in set(SUBJECTS) - {subject}:
            names = [t.name for t in trials if t.setting == other]
            assert [t.name for t in val if t.setting == other] == names[1::4]
        tested += [t.name for t in test]
    assert sorted(tested) == sorted(t.name for t in trials)
    with pytest.raises(DataError, match="X99"):
        subject_fold(trials, "X99")
    with pytest.raises(DataError, match="single-person"):
        subject_fold(load_trials(data_dir, "group", "eval"), "X05")


def test_validation_errors_are_the_runtime_hip_metrics(data_dir):
    """The IPM stage's (hipADE, hipFDE) equal the §7 metrics of a model set with the same
    networks: the restored root sits on the IPM hip point."""
    seeds = _load_seeds_script()
    nets = IPMNets(IPMNetConfig(lstm_hidden=16, rod_hidden=8, interaction_hidden=(16, 16)))
    with torch.no_grad():  # a non-trivial self-force
        for p in nets.self_force.parameters():
            p.add_(0.05 * torch.randn_like(p))
    trials = load_trials(data_dir, "single", "eval")[:4]
    config = TrainConfig()
    ade, fde = validation_errors(nets, to_torch(batch_trials(trials)), config.single)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "set"
        seeds.export_with_restoration(folder, nets, nets, REPO_ROOT / "models", config)
        manifest = read_model_set(folder)
        shipped = read_model_set(REPO_ROOT / "models")
        assert manifest["run_id"] == shipped["run_id"]
        metrics = evaluate(trials, load_predictor(folder))["metrics"]
    assert metrics["hip_ade"] == pytest.approx(ade, rel=1e-4)
    assert metrics["hip_fde"] == pytest.approx(fde, rel=1e-4)
    assert fde > ade > 0.01


def test_mean_std_is_the_sample_statistic():
    seeds = _load_seeds_script()
    stat = seeds.mean_std([0.1, 0.2, 0.6])
    assert stat["mean"] == pytest.approx(0.3) and stat["n"] == 3
    assert stat["std"] == pytest.approx(np.std([0.1, 0.2, 0.6], ddof=1))
    assert seeds.mean_std([0.4])["std"] == 0.0


def _load_seeds_script():
    spec = importlib.util.spec_from_file_location(
        "seeds", REPO_ROOT / "scripts" / "studies" / "seeds.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
