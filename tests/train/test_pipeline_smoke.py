"""Every training stage for a few steps, ONNX export, and torch ↔ onnxruntime parity."""

import json
import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from ldp_core.data import load_trials  # noqa: E402
from ldp_core.errors import ModelError  # noqa: E402
from ldp_core.evaluate import evaluate  # noqa: E402
from ldp_core.physics.inputs import batch_trials  # noqa: E402
from ldp_core.physics.rollout import rollout  # noqa: E402
from ldp_core.runtime.model_files import OnnxModel, data_hash, sha256_file  # noqa: E402
from ldp_core.runtime.predictor import load_predictor, read_manifest  # noqa: E402
from ldp_core.training.export_ipm import export_ipm  # noqa: E402
from ldp_core.training.ipm_model import IPMNetConfig, IPMNets, TorchLearnedForces  # noqa: E402
from ldp_core.training.pipeline import GROUP_PHYSICS, TrainConfig, train_all  # noqa: E402

pytestmark = [pytest.mark.data, pytest.mark.torch]


@pytest.fixture(scope="module")
def smoke_models(tmp_path_factory, data_dir):
    out = tmp_path_factory.mktemp("smoke_models")
    summary = train_all(data_dir, out, TrainConfig.smoke(), log=lambda m: None, limit_trials=3)
    return out, summary


def random_nets(seed=0):
    torch.manual_seed(seed)
    nets = IPMNets(IPMNetConfig(lstm_hidden=32, rod_hidden=16, interaction_hidden=(32, 32)))
    for p in nets.parameters():
        torch.nn.init.normal_(p, std=0.1)
    return nets


def test_smoke_training_runs_every_stage_and_exports(smoke_models, data_dir):
    out, summary = smoke_models
    for stage in ("ipm_single", "ipm_group_start", "interaction_pretrain", "ipm_group",
                  "restoration"):  # fmt: skip
        assert stage in summary["stages"]
    # The single-person stage fitted every trial to its fixed stop (no validation choice);
    # the group stage's start chose its checkpoint on the carve's validation trials.
    single = summary["stages"]["ipm_single"]
    assert single["best_iteration"] == TrainConfig.smoke().single.stop_iteration
    assert single["best_val_hip"] is None and single["val_hip"] == []
    assert summary["stages"]["ipm_group_start"]["val_hip"]
    meta = json.loads((out / "ipm_single_self_force.json").read_text())["meta"]
    fitted = set(meta["ipm_single_fit_trials"])
    assert set(meta["validation_trials"]["single"]) <= fitted
    manifest = read_manifest(out)  # verifies every file, run id and physics setting
    assert manifest == json.loads((out / "ldp.json").read_text())
    restoration = json.loads((out / "restore_lower_decoder.json").read_text())["meta"]
    assert manifest["run_id"] == restoration["run_id"]
    assert len(manifest["files"]) == 22  # ten networks + the artist stage, with sidecars
    for scenario in ("single", "group"):
        mu = manifest["ipm"][scenario]["friction_mu"]
        assert mu > 0
        for part in ("self_force", "rod_length", "interaction"):
            name = f"ipm_{scenario}_{part}"
            sidecar = json.loads((out / f"{name}.json").read_text())
            assert sidecar["sha256"] == sha256_file(out / f"{name}.onnx")
            assert manifest["files"][f"{name}.onnx"] == sidecar["sha256"]
            assert sidecar["meta"]["data_hash"] == data_hash(data_dir)
            assert sidecar["meta"]["run_id"] == manifest["run_id"]
            assert sidecar["meta"]["friction_mu"] == mu
            physics = sidecar["meta"]["training_config"][scenario]["physics"]
            assert physics == manifest["ipm"][scenario]["physics"]


def test_ipm_networks_torch_onnx_parity(tmp_path):
    """Each exported network matches torch on fixed inputs (atol 1e-4 N, float32)."""
    nets = random_nets()
    export_ipm(nets, tmp_path, {"data_hash": "test"})
    rng = np.random.default_rng(0)
    feats7 = rng.normal(0, 0.5, (5, 7)).astype(np.float32)
    feats7[:, 6] = 70
    h = rng.normal(0, 0.5, (5, 32)).astype(np.float32)
    c = rng.normal(0, 0.5, (5, 32)).astype(np.float32)
    got = OnnxModel.load(tmp_path / "ipm_self_force.onnx").run({"features": feats7, "h": h, "c": c})
    with torch.no_grad():
        ref = nets.self_force(*(torch.tensor(a) for a in (feats7, h, c)))
    for key, r in zip(("force", "h_next", "c_next"), ref, strict=True):
        np.testing.assert_allclose(got[key], r.numpy(), atol=1e-4, rtol=1e-5)
    f13 = rng.normal(0, 1, (5, 13)).astype(np.float32)
    got = OnnxModel.load(tmp_path / "ipm_rod_length.onnx").run({"features": f13})
    np.testing.assert_allclose(
        got["delta"], nets.rod(torch.tensor(f13)).detach().numpy(), atol=1e-6
    )
    f10 = rng.normal(0, 1, (5, 10)).astype(np.float32)
    got = OnnxModel.load(tmp_path / "ipm_interaction.onnx").run({"features": f10})
    ref = nets.interaction(torch.tensor(f10)).detach().numpy()
    np.testing.assert_allclose(got["force"], ref, atol=1e-3, rtol=1e-5)


def test_onnx_group_rollout_is_deterministic(data_dir, smoke_models):
    predictor = load_predictor(smoke_models[0])
    trial = load_trials(data_dir, "group", "eval")[0]
    q, rod, _ = predictor.rollout_trial(trial)
    for _ in range(5):  # bitwise: numpy's SIMD sin/cos once made runs differ in the last bit
        q2, rod2, _ = predictor.rollout_trial(trial)
        np.testing.assert_array_equal(q, q2)
        np.testing.assert_array_equal(rod, rod2)
    assert q.shape == (trial.num_people, trial.num_frames, 4) and np.all(np.isfinite(q))


def test_onnx_rollout_matches_torch_rollout_with_same_weights(tmp_path, data_dir):
    """A whole group rollout (every learned force) through onnxruntime vs torch float64."""
    from ldp_core.runtime.ipm_forces import OnnxLearnedForces

    nets = random_nets(1)
    for p in nets.self_force.parameters():
        p.data *= 0.3
    export_ipm(nets, tmp_path, {"data_hash": "test"})
    forces = OnnxLearnedForces.load(tmp_path, "ipm", float(nets.mu().detach()))
    trial = load_trials(data_dir, "group", "eval")[0]
    batch = batch_trials([trial])
    steps = trial.num_frames - 1
    ours = rollout(batch.inputs, steps, forces, GROUP_PHYSICS)
    tin = type(batch.inputs)(*(None if a is None else torch.tensor(a) for a in batch.inputs))
    with torch.no_grad():
        ref = rollout(tin, steps, TorchLearnedForces(nets.double()), GROUP_PHYSICS)
    hip_gap = np.abs(ours.q[..., :2] - ref.q[..., :2].numpy()).max()
    print(f"max cart position gap onnxruntime vs torch over {steps} steps: {hip_gap:.2e} m")
    assert hip_gap < 1e-3


def test_predictor_is_deterministic_and_cli_evaluates_model(tmp_path, data_dir, smoke_models):
    out, _ = smoke_models
    predictor = load_predictor(out)
    trial = load_trials(data_dir, "single", "eval")[0]
    a, b = predictor.predict(trial), predictor.predict(trial)
    np.testing.assert_array_equal(a[0].rotations, b[0].rotations)
    from ldp_core.cli import main

    res = tmp_path / "res.json"
    args = ["evaluate", "--data", str(data_dir), "--scenario", "single", "--model", str(out)]
    assert main([*args, "--out", str(res)]) == 0
    metrics = json.loads(res.read_text())["metrics"]
    direct = evaluate(load_trials(data_dir, "single", "eval"), predictor)["metrics"]
    assert metrics == pytest.approx(direct, rel=1e-12)  # the CLI reports this model's numbers
    assert 0 < metrics["mpjpe"] < 2.0 and metrics["mble"] < 1e-6


def test_tampered_model_file_is_refused(tmp_path, smoke_models):
    out, _ = smoke_models
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    onnx = bad / "ipm_group_interaction.onnx"
    data = bytearray(onnx.read_bytes())
    data[len(data) // 2] ^= 0xFF
    onnx.write_bytes(bytes(data))
    with pytest.raises(ModelError, match="ipm_group_interaction"):
        load_predictor(bad)
    (bad / "ldp.json").unlink()
    with pytest.raises(ModelError, match="ldp.json"):
        load_predictor(bad)


def test_inference_does_not_import_torch(smoke_models):
    out, _ = smoke_models
    code = (
        "import sys; from ldp_core.runtime.predictor import load_predictor; "
        f"load_predictor({str(out)!r}); assert 'torch' not in sys.modules, 'torch imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_validation_of_a_set_that_fitted_it_warns(smoke_models, data_dir, capsys):
    """The recipe's single-person IPM fits the validation carve too: ``ldp evaluate --split
    validation`` says its single-person numbers are not held out (groups: no warning)."""
    from ldp_core.cli import main

    out, _ = smoke_models
    args = ["evaluate", "--data", str(data_dir), "--split", "validation", "--model", str(out)]
    assert main([*args, "--scenario", "single"]) == 0
    err = capsys.readouterr().err
    assert "warning: the single-person IPM" in err and "not held out" in err
    assert main([*args, "--scenario", "group"]) == 0
    assert "warning" not in capsys.readouterr().err
