"""Restoration training (torch): smoke training of every stage on real trials, export,
torch ↔ onnxruntime parity (each network and the whole autoregressive restoration), exact
bone lengths, and a torch-free runtime."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

from ldp_core.errors import ModelError  # noqa: E402
from ldp_core.kinematics import forward_kinematics, motion_positions  # noqa: E402
from ldp_core.physics.mapping import pendulum_to_hip, skeleton_to_pendulum  # noqa: E402
from ldp_core.runtime import restoration_features as rf  # noqa: E402
from ldp_core.runtime.model_files import OnnxModel  # noqa: E402
from ldp_core.runtime.restoration import MODEL_FILES, Restorer  # noqa: E402
from ldp_core.training.restoration_steps import restore_torch  # noqa: E402
from ldp_core.training.train_restoration import (  # noqa: E402
    STAGES,
    RestorationConfig,
    export_trained,
    fit_restoration,
    train_restoration,
)

pytestmark = [pytest.mark.torch, pytest.mark.data]
#: float32 networks, identical graphs: per-network outputs agree to float32 rounding.
NET_ATOL, NET_RTOL = 1e-5, 1e-4
#: Whole restoration: numpy float64 features vs torch float32 features, 60 frames.
ROLLOUT_ATOL = 1e-5  # m (measured: < 1e-6 m after the smoke training)


@pytest.fixture(scope="module")
def trials(data_dir):
    from ldp_core.data import load_trials
    from ldp_core.training.splits import carve_validation

    fit_s, val_s = carve_validation(load_trials(data_dir, "single", "train"))
    fit_g, val_g = carve_validation(load_trials(data_dir, "group", "train"))
    return fit_s[:2] + fit_g[:1], val_s[:1] + val_g[:1]


@pytest.fixture(scope="module")
def trained(trials, tmp_path_factory, data_dir):
    """Smoke-trained torch models, their training report and their exported folder."""
    out = tmp_path_factory.mktemp("restoration")
    lines: list[str] = []
    config = RestorationConfig.smoke()
    models, report = fit_restoration(*trials, config, log=lines.append)
    export_trained(models, report, config, out, data_dir)
    return models, report, out, lines


def _inputs(model: OnnxModel, rng: np.random.Generator, batch: int = 5) -> dict:
    return {
        s["name"]: rng.normal(size=(batch, *s["shape"][1:])).astype(np.float32)
        for s in model.sidecar["inputs"]
    }


def test_smoke_training_runs_every_stage_and_exports(trained, data_dir):
    _, report, out, lines = trained
    config = RestorationConfig.smoke()
    for stage in STAGES:
        history = report["stages"][stage]["history"]
        assert [h["epoch"] for h in history] == list(range(1, 3))  # val_every = 1
        assert report["stages"][stage]["best_val_mpjpe"] == min(h["val_mpjpe"] for h in history)
        assert sum(f"] {stage} epoch" in line for line in lines) == config.cvae_epochs
    assert all(np.isfinite(v) and 0 < v < 1.0 for v in report["validation"].values())
    run_ids = set()
    for role, name in MODEL_FILES.items():
        sidecar = json.loads((out / name).with_suffix(".json").read_text())
        assert sidecar["meta"]["role"] == role
        assert len(sidecar["meta"]["data_hash"]) == 64
        assert sidecar["meta"]["config"]["latent"] == config.latent
        assert len(sidecar["meta"]["statistics"]["lower_frame"]["std"]) == rf.LOWER_FRAME_DIM
        run_ids.add(sidecar["meta"]["run_id"])
        assert (out / name).stat().st_size < 1_000_000
    assert len(run_ids) == 1


def test_train_restoration_end_to_end(trials, tmp_path, data_dir):
    lines: list[str] = []
    summary = train_restoration(
        *trials, RestorationConfig.smoke(), tmp_path, lines.append, data_dir=data_dir
    )
    json.dumps(summary)  # JSON-ready: the pipeline writes it into its training summary
    assert sorted(summary["paths"]) == sorted(MODEL_FILES)
    assert summary["validation"]["frozen_all"] > 0 and "exported 4 networks" in lines[-1]
    Restorer.load(tmp_path)


def test_time_budget_stops_every_stage_early(trials):
    lines: list[str] = []
    config = dataclasses.replace(RestorationConfig.smoke(), time_budget_s=1e-3)
    _, report = fit_restoration(*trials, config, log=lines.append)
    for stage in STAGES:
        assert [h["epoch"] for h in report["stages"][stage]["history"]] == [1]
        assert any(f"{stage}: time budget reached, stopping after epoch 1" in x for x in lines)


def test_each_network_torch_onnx_parity(trained):
    models, _, out, _ = trained
    modules = {
        "lower_decoder": models.lower.decoder,
        "lower_sampler": models.lower_sampler,
        "upper_decoder": models.upper.decoder,
        "upper_sampler": models.upper_sampler,
    }
    rng = np.random.default_rng(1)
    for role, module in modules.items():
        onnx_model = OnnxModel.load(out / MODEL_FILES[role])
        feed = _inputs(onnx_model, rng)
        got = next(iter(onnx_model.run(feed).values()))
        with torch.no_grad():
            want = module(*(torch.from_numpy(feed[n]) for n in onnx_model.input_names)).numpy()
        assert got.shape == want.shape
        np.testing.assert_allclose(got, want, atol=NET_ATOL, rtol=NET_RTOL, err_msg=role)


def _scene(trial, frames: int):
    q, rod, height = [], [], []
    for n in range(trial.num_people):
        pend = skeleton_to_pendulum(np.asarray(trial.positions[n]))
        q.append(pend.q[:frames])
        rod.append(pend.rod_length[:frames])
        height.append(float(pend.cart_height))
    return np.stack(q), np.stack(rod), np.array(height)


def test_runtime_restoration_matches_torch_and_keeps_bones(trained, trials):
    models, _, out, _ = trained
    trial = trials[0][2]  # a group trial: several people restored in one batch
    frames = 60
    q, rod, height = _scene(trial, frames)
    restorer = Restorer.load(out)
    motions = restorer.restore(list(trial.motions), q, rod, height)
    assert len(motions) == trial.num_people
    offsets = np.stack([m.offsets for m in trial.motions])
    want = restore_torch(
        models,
        offsets,
        np.stack([m.root_positions[0] for m in trial.motions]),
        np.stack([m.rotations[0] for m in trial.motions]),
        q,
        rod,
        height,
    ).numpy()
    got = np.stack([motion_positions(m) for m in motions])
    assert got.shape == (trial.num_people, frames, 22, 3) and np.all(np.isfinite(got))
    np.testing.assert_allclose(got, want, atol=ROLLOUT_ATOL)
    for n, motion in enumerate(motions):
        original = trial.motions[n]
        # Frame 0 is the given frame, exactly.
        np.testing.assert_array_equal(motion.rotations[0], original.rotations[0])
        np.testing.assert_array_equal(motion.root_positions[0], original.root_positions[0])
        # Later hips sit on the IPM hip point; bones keep the person's offsets.
        hip = pendulum_to_hip(q[n], rod[n], height[n])
        np.testing.assert_allclose(got[n, 1:, 0], hip[1:], atol=1e-12)
        for parent, child in [(rf.PARENTS[c], c) for c in range(1, 22)]:
            length = np.linalg.norm(got[n, :, child] - got[n, :, parent], axis=-1)
            np.testing.assert_allclose(length, np.linalg.norm(original.offsets[child]), atol=1e-12)
        rot = motion.rotations
        np.testing.assert_allclose(
            rot @ rot.swapaxes(-1, -2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-9
        )


def test_restoration_of_a_training_trial_is_finite_and_close_to_start(trained, trials):
    """After the smoke training, GT-IPM restoration of a whole fit trial stays finite and
    within a metre of the recording (a blow-up would leave that range)."""
    _, _, out, _ = trained
    trial = trials[0][0]
    q, rod, height = _scene(trial, trial.num_frames)
    motions = Restorer.load(out).restore(list(trial.motions), q, rod, height)
    pos = motion_positions(motions[0])
    assert np.all(np.isfinite(pos))
    assert np.max(np.linalg.norm(pos - trial.positions[0], axis=-1)) < 1.0


def test_torch_forward_kinematics_matches_numpy(trials):
    motion = trials[0][0].motions[0]
    t = motion.num_frames
    off = torch.as_tensor(np.broadcast_to(motion.offsets, (t, 22, 3)).copy(), dtype=torch.float32)
    got = rf.forward_kinematics(
        off,
        torch.tensor(np.array(motion.root_positions), dtype=torch.float32),
        torch.tensor(np.array(motion.rotations), dtype=torch.float32),
    )
    want = forward_kinematics(motion.offsets, motion.root_positions, motion.rotations)
    np.testing.assert_allclose(got.numpy(), want, atol=1e-5)


def test_restorer_rejects_networks_from_different_runs(trained, tmp_path):
    _, _, out, _ = trained
    for name in MODEL_FILES.values():
        shutil.copy(out / name, tmp_path / name)
        shutil.copy((out / name).with_suffix(".json"), (tmp_path / name).with_suffix(".json"))
    sidecar_path = (tmp_path / MODEL_FILES["upper_sampler"]).with_suffix(".json")
    sidecar = json.loads(sidecar_path.read_text())
    sidecar["meta"]["run_id"] = "another-run"
    sidecar_path.write_text(json.dumps(sidecar))
    with pytest.raises(ModelError, match="different training runs"):
        Restorer.load(tmp_path)
    sidecar["meta"]["run_id"], sidecar["meta"]["feature_version"] = "x", 0
    sidecar_path.write_text(json.dumps(sidecar))
    with pytest.raises(ModelError, match="feature_version"):
        Restorer.load(tmp_path)
    sidecar_path.unlink()
    with pytest.raises(ModelError, match="sidecar missing"):
        Restorer.load(tmp_path)


def test_runtime_import_leaves_torch_out():
    code = (
        "import sys, ldp_core.runtime.restoration, ldp_core.runtime.model_files, "
        "ldp_core.runtime.restoration_features; "
        "bad = [m for m in ('torch', 'bpy') if m in sys.modules]; "
        "assert not bad, bad"
    )
    repo = Path(__file__).resolve().parents[2]
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(repo), os.environ.get("PYTHONPATH", "")]),
    }
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=repo, env=env
    )
    assert result.returncode == 0, result.stderr


def _fake_rollouts(trials, shift_per_frame=0.01, lean=0.05):
    """IPM 'rollouts' that drift forward ``shift_per_frame`` m per frame and lean more."""
    out = {}
    for trial in trials:
        pend = skeleton_to_pendulum(np.asarray(trial.positions))
        q = pend.q.copy()
        q[..., 0] += shift_per_frame * np.arange(trial.num_frames)
        q[..., 2] += lean
        out[trial.name] = (q, pend.rod_length.copy())
    return out


def test_bank_from_rollouts_puts_the_recorded_body_on_the_predicted_hip(trials):
    from ldp_core.training.restoration_data import build_bank

    fit = trials[0]
    rollouts = _fake_rollouts(fit)
    both = build_bank(fit, rollouts)
    only = build_bank(fit, rollouts, recorded=False)
    recorded = build_bank(fit)
    assert len(both.names) == 2 * len(recorded.names) == 2 * len(only.names)
    assert all(n.endswith("@rollout") for n in only.names)
    # The body sits on the predicted pendulum's hip, its shape (joints around the hip) and
    # rotations are the recorded ones.
    np.testing.assert_allclose(only.positions[:, 0], only.hip(torch.arange(only.num_frames)),
                               atol=2e-5)  # fmt: skip
    rel = lambda b: b.positions - b.positions[:, :1]  # noqa: E731
    np.testing.assert_allclose(rel(only), rel(recorded), atol=2e-5)
    np.testing.assert_array_equal(only.rotations, recorded.rotations)
    shift = (only.positions[:, 0] - recorded.positions[:, 0]).numpy()
    assert np.abs(shift).max() > 0.05  # the predicted hips really differ
    with pytest.raises(ValueError, match="no IPM rollout"):
        build_bank(fit, {})


def test_training_on_rollouts_needs_them_and_runs(trials):
    config = dataclasses.replace(RestorationConfig.smoke(), ipm_source="both",
                                 sampler_epochs=1, cvae_epochs=1)  # fmt: skip
    with pytest.raises(ValueError, match="needs the IPM rollouts"):
        fit_restoration(*trials, config, log=lambda _: None)
    rollouts = _fake_rollouts(trials[0] + trials[1])
    lines: list[str] = []
    _, report = fit_restoration(*trials, config, log=lines.append, rollouts=rollouts)
    people = sum(t.num_people for t in trials[0])
    assert report["fit_sequences"] == 2 * people
    assert any(f"{2 * people} fit sequences" in line for line in lines)
    assert np.isfinite(report["validation"]["mpjpe_all"])
