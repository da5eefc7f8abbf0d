"""scripts/studies/kfold.py end to end with tiny training (``--smoke``, one fold), its
``--reuse`` and ``--table`` paths, and the input noise of the training recipe."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

from ldp_core.data import load_trials  # noqa: E402
from ldp_core.training.ipm_model import IPMNetConfig, IPMNets  # noqa: E402
from ldp_core.training.splits import carve_validation  # noqa: E402
from ldp_core.training.train_ipm import input_noise  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.torch


def _kfold():
    folder = REPO_ROOT / "scripts" / "studies"
    spec = importlib.util.spec_from_file_location("kfold", folder / "kfold.py")
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(folder))  # as `python scripts/studies/kfold.py` finds seeds.py
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(folder))
    return module


@pytest.mark.data
def test_smoke_fold_scores_its_held_out_trials_and_reuse_rescores(data_dir, tmp_path, capsys):
    kfold = _kfold()
    out = tmp_path / "kfold.json"
    argv = ["--data", str(data_dir), "--smoke", "--fold", "1", "--runs", str(tmp_path / "runs"),
            "--restoration-from", str(REPO_ROOT / "models"), "--json", str(out)]  # fmt: skip
    assert kfold.main(argv) == 0
    entry = json.loads(out.read_text())["variants"]["noise"]
    (fold,) = entry["folds"]
    _, val = carve_validation(load_trials(data_dir, "single", "train"))
    assert fold["held_out_trials"] == [t.name for t in val]  # fold 1 of 4 is the carve
    assert (fold["fit_trials"], fold["validation_trials"]) == (24, 8)
    # the checkpoint is chosen on the held-out fold: the runtime's hipADE is the trainer's
    assert fold["held_out"]["hip_ade"] == pytest.approx(fold["validation_hip_ade"], rel=1e-4)
    assert fold["held_out"]["hip_ade"] < fold["frozen"]["hip_ade"]
    assert fold["rules"]["ade"]["iteration"] == fold["best_iteration"]
    assert fold["rules"]["ade"]["hip_fde"] == pytest.approx(fold["held_out"]["hip_fde"], rel=1e-4)
    assert not fold["reused"] and entry["k"] == 4 and entry["smoke"]
    assert entry["command"].startswith(".venv/bin/python scripts/studies/kfold.py --data")
    assert (tmp_path / "runs" / "noise" / "fold_1" / "ldp.json").is_file()

    assert kfold.main([*argv, "--reuse"]) == 0
    again = json.loads(out.read_text())["variants"]["noise"]["folds"][0]
    assert again["reused"] and again["held_out"] == fold["held_out"]
    capsys.readouterr()
    assert kfold.main([*argv, "--reuse", "--folds", "5"]) == 2  # fold 1 of 5 is another fold
    assert "--reuse:" in capsys.readouterr().err
    assert kfold.main(["--table", "--json", str(out)]) == 0
    table = capsys.readouterr().out
    assert f"| 1 | 8 | {fold['best_iteration']} | {fold['held_out']['hip_ade']:.4f} |" in table


def test_input_noise_perturbs_the_state_features_of_training_steps_only():
    nets = IPMNets(IPMNetConfig(lstm_hidden=4, rod_hidden=4, interaction_hidden=(4,)))
    seen = []
    nets.rod.register_forward_hook(lambda module, args, out: seen.append(args[0].clone()))
    features = torch.ones(3, 13)
    with input_noise(nets, 0.05):
        nets.rod(features)
        with torch.no_grad():
            nets.rod(features)
    nets.rod(features)
    noisy, clean, after = seen
    assert torch.equal(clean, features) and torch.equal(after, features)
    assert torch.equal(noisy[:, 6:], features[:, 6:])
    scaled = (noisy[:, :6] - 1) / torch.tensor([0.1, 0.1, 1.0, 1.0, 1.0, 1.0])
    assert 0 < scaled.abs().max() < 0.05 * 6


def test_the_variants_name_the_noise_they_train_with():
    kfold = _kfold()
    from ldp_core.training.pipeline import TrainConfig

    assert TrainConfig().single.input_noise == 0.05  # the shipped recipe: the swa variant
    assert kfold.VARIANTS["noise"].overrides["input_noise"] == TrainConfig().single.input_noise
    swa, single = kfold.VARIANTS["swa"].overrides, TrainConfig().single
    assert (single.input_noise, single.stop_iteration, single.average_from) == (
        swa["input_noise"], swa["stop_iteration"], swa["average_from"])  # fmt: skip
    # The folds were full batches (22-24 fit trials): the recipe keeps every fit trial in
    # each step however many there are (32 shipped, up to 35 in a subject fold).
    assert single.batch_size >= 35
    assert kfold.VARIANTS["baseline"].overrides["input_noise"] == 0.0
    assert kfold.VARIANTS["fde"].overrides["input_noise"] == 0.0
