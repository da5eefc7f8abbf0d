"""Training of skeleton restoration (spec §6): CVAE-lower, lower sampler, CVAE-upper,
upper sampler, in that order, then ONNX export.

Every stage trains on rollouts (windows of the fit sequences, scheduled sampling: after a
teacher-forced start the model continues from its own prediction with a probability that
rises to ``own_probability_max``) and keeps the epoch with the lowest validation error of
an autoregressive restoration of the whole validation sequences from frame 0, driven by
the recorded (ground-truth) IPM states. Validation trials come from ``carve_validation``;
the eval split is never used here.

Run: ``python -m ldp_core.training.train_restoration --out DIR --ipm-from models/
[--smoke] [--ipm-source recorded|rollouts|both]`` (the rollouts come from the IPM of the
model set ``--ipm-from``; the pipeline uses the IPM it has just trained).
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import math
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..runtime import restoration_features as rf
from ..runtime.model_files import data_hash
from ..runtime.restoration import MODEL_FILES
from .export import export_onnx
from .restoration import CVAE, LatentSampler
from .restoration_data import build_bank, compute_stats, sample_windows, sequence_grid
from .restoration_steps import (
    LossWeights,
    RestorationModels,
    make_step,
    rollout_error,
    rollout_windows,
)

STAGES = ("lower_cvae", "lower_sampler", "upper_cvae", "upper_sampler")
#: Relative CPU cost of one epoch of each stage (measured), to share the time budget.
STAGE_COST = {"lower_cvae": 1.0, "lower_sampler": 2.2, "upper_cvae": 1.3, "upper_sampler": 2.8}


@dataclass
class RestorationConfig:
    """Hyper-parameters of restoration training; defaults = the full run (about 10–15 min on
    one CPU core). Chosen on validation, see docs/restoration.md: learning rates 10× the
    spec's (1e-4 under-trains in this budget), decoders fine-tuned with the samplers,
    32-step sampler rollouts, and sequences driven by both the recorded IPM and the
    trained physics' own rollouts at half the epochs (``ipm_source="both"``, over three
    seeds each, ``scripts/studies/restoration_study.py``). KL weight 0.005 as in the spec;
    ``squared_loss=False`` (per joint Euclidean errors) was tried and was not better."""

    latent: int = 64
    hidden: int = 256
    experts: int = 4
    gate_hidden: int = 64
    sampler_hidden: int = 256
    cvae_lr: float = 1e-3
    cvae_lr_end: float = 1e-6
    sampler_lr: float = 1e-3
    sampler_lr_end: float = 1e-5
    kl_weight: float = 0.005
    latent_match_weight: float = 0.1
    rotation_weight: float = 1.0
    position_weight: float = 1.0
    cvae_epochs: int = 10
    sampler_epochs: int = 15
    cvae_window: int = 8
    sampler_window: int = 32
    batch_size: int = 64
    sampler_batch_size: int = 16
    teacher_fraction: float = 0.1
    ramp_fraction: float = 0.4
    own_probability_max: float = 1.0
    finetune_decoder: bool = True
    squared_loss: bool = True
    grad_clip: float = 10.0
    val_every: int = 2
    #: What drives the training sequences (and the validation rollouts that choose the
    #: epochs): "recorded" = the IPM states mapped from the recorded poses; "rollouts" =
    #: the trained physics' own rollouts of the same trials (``build_bank``); "both" = one
    #: sequence of each per person (twice the frames per epoch).
    ipm_source: str = "both"
    #: Wall-clock guard (s) for the whole restoration training; None = no limit.
    time_budget_s: float | None = 1140.0
    threads: int = 1
    seed: int = 0

    @classmethod
    def smoke(cls) -> RestorationConfig:
        """A few steps of every stage with small networks (tests)."""
        return cls(
            latent=8, hidden=32, experts=2, gate_hidden=16, sampler_hidden=32,
            cvae_lr=1e-3, cvae_lr_end=1e-4, sampler_lr=1e-3, sampler_lr_end=1e-4,
            cvae_epochs=2, sampler_epochs=2, cvae_window=4, sampler_window=6,
            batch_size=16, sampler_batch_size=16, teacher_fraction=0.0, ramp_fraction=1.0,
            val_every=1, threads=1, time_budget_s=None, ipm_source="recorded",
        )  # fmt: skip


def build_models(config: RestorationConfig, stats: dict) -> RestorationModels:
    """Fresh networks with their standardisation statistics set from ``stats``."""

    def arr(*keys, field):
        return np.concatenate([np.asarray(stats[k][field]) for k in keys])

    c = config
    lower = CVAE(rf.LOWER_FRAME_DIM, rf.LOWER_OUT_DIM, c.latent, c.hidden, c.experts, c.gate_hidden)
    upper = CVAE(
        rf.UPPER_FRAME_DIM + rf.LOWER_FRAME_DIM,
        rf.UPPER_OUT_DIM,
        c.latent,
        c.hidden,
        c.experts,
        c.gate_hidden,
    )
    lower.set_stats(
        arr("lower_frame", field="mean"),
        arr("lower_frame", field="std"),
        arr("lower_delta", field="mean"),
        arr("lower_delta", field="std"),
    )
    up_in = ("upper_frame", "lower_frame")
    upper.set_stats(
        arr(*up_in, field="mean"),
        arr(*up_in, field="std"),
        arr("upper_delta", field="mean"),
        arr("upper_delta", field="std"),
    )
    lower_sampler = LatentSampler(rf.LOWER_FRAME_DIM + rf.IPM_DIM, c.latent, c.sampler_hidden)
    lower_sampler.in_norm.set_stats(
        arr("lower_frame", "ipm", field="mean"), arr("lower_frame", "ipm", field="std")
    )
    upper_sampler = LatentSampler(
        rf.UPPER_FRAME_DIM + rf.LOWER_FRAME_DIM + rf.IPM_DIM, c.latent, c.sampler_hidden
    )
    upper_sampler.in_norm.set_stats(
        arr(*up_in, "ipm", field="mean"), arr(*up_in, "ipm", field="std")
    )
    return RestorationModels(lower, upper, lower_sampler, upper_sampler)


def _own_probability(config: RestorationConfig, epoch: int, epochs: int) -> float:
    start = config.teacher_fraction * epochs
    ramp = max(config.ramp_fraction * epochs, 1e-9)
    return config.own_probability_max * min(1.0, max(0.0, (epoch - start + 1) / ramp))


def _train_stage(stage, models, fit, val, weights, config, log, t0, deadline=None) -> dict:
    """Train the networks of one stage; keep the epoch with the best validation MPJPE.

    ``deadline`` (``time.perf_counter()`` value): stop early when another epoch would
    end after it (a guard for the overall time budget, logged when it acts)."""
    trained = {
        "lower_cvae": [models.lower],
        "lower_sampler": [models.lower_sampler],
        "upper_cvae": [models.upper],
        "upper_sampler": [models.upper_sampler],
    }[stage]
    if config.finetune_decoder and stage == "lower_sampler":
        trained.append(models.lower.decoder)
    if config.finetune_decoder and stage == "upper_sampler":
        trained.append(models.upper.decoder)
    for module in models.modules().values():
        module.requires_grad_(False)
        module.eval()
    params = [p for m in trained for p in m.parameters()]
    for m in trained:
        m.requires_grad_(True)
        m.train()
    is_cvae = stage.endswith("cvae")
    epochs = config.cvae_epochs if is_cvae else config.sampler_epochs
    window = min(
        config.cvae_window if is_cvae else config.sampler_window, int(fit.lengths.min()) - 1
    )
    lr, lr_end = (
        (config.cvae_lr, config.cvae_lr_end)
        if is_cvae
        else (config.sampler_lr, config.sampler_lr_end)
    )
    rng = np.random.default_rng(config.seed + STAGES.index(stage))
    gen = torch.Generator().manual_seed(config.seed + STAGES.index(stage))
    batch_size = config.batch_size if is_cvae else config.sampler_batch_size
    batches = math.ceil(len(sample_windows(fit, window, rng)) / batch_size)
    total_steps = max(1, epochs * batches)
    opt = torch.optim.Adam(params, lr=lr)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda k: 1.0 - (1.0 - lr_end / lr) * min(1.0, k / total_steps)
    )
    train_step = make_step(stage, models, fit, weights, sample=True, gen=gen)
    val_step = make_step(
        "full" if stage == "upper_sampler" else stage, models, val, weights, sample=False
    )
    joints = {"lower": rf.LOWER_JOINTS, "upper": rf.UPPER_ROTATED}[stage.split("_")[0]]
    if stage == "upper_sampler":
        joints = list(range(22))
    grid, mask = sequence_grid(val)
    best, best_state, history = math.inf, None, []
    stage_start = time.perf_counter()
    for epoch in range(epochs):
        own = _own_probability(config, epoch, epochs)
        starts = sample_windows(fit, window, rng)
        rng.shuffle(starts)
        losses = []
        for b in range(0, len(starts), batch_size):
            batch = torch.as_tensor(starts[b : b + batch_size])
            loss = rollout_windows(train_step, fit, batch, window, own, gen)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, config.grad_clip)
            opt.step()
            sched.step()
            losses.append(float(loss.detach()))
        line = (
            f"[restoration] {stage} epoch {epoch + 1}/{epochs} loss {np.mean(losses):.3f} "
            f"own {own:.2f} lr {sched.get_last_lr()[0]:.1e}"
        )
        now = time.perf_counter()
        stop = deadline is not None and now + (now - stage_start) / (epoch + 1) > deadline
        stop = stop and epoch + 1 < epochs
        if (epoch + 1) % config.val_every == 0 or epoch + 1 == epochs or stop:
            for m in trained:
                m.eval()
            err = rollout_error(val_step, val, grid, mask, joints)
            for m in trained:
                m.train()
            history.append({"epoch": epoch + 1, "loss": float(np.mean(losses)), "val_mpjpe": err})
            line += f" val_mpjpe {err * 100:.2f} cm"
            if err < best:
                best = err
                best_state = [copy.deepcopy(m.state_dict()) for m in trained]
                line += " *"
        log(f"{line} ({time.perf_counter() - t0:.0f} s)")
        if stop:
            log(f"[restoration] {stage}: time budget reached, stopping after epoch {epoch + 1}")
            break
    for m, state in zip(trained, best_state, strict=True):
        m.load_state_dict(state)
        m.eval()
        m.requires_grad_(False)
    best_epoch = min(history, key=lambda h: h["val_mpjpe"])["epoch"]
    return {"best_val_mpjpe": best, "best_epoch": best_epoch, "history": history}


def evaluate_restoration(models: RestorationModels, bank, weights: LossWeights) -> dict:
    """MPJPE (m) of full restoration of every sequence of ``bank`` from its frame 0 driven
    by the recorded IPM states: all joints, lower and upper body; and the same for the
    frozen first pose carried by the recorded hip (``frozen_*``, the reference to beat)."""
    grid, mask = sequence_grid(bank)
    step = make_step("full", models, bank, weights, sample=False)

    def frozen(state, i, n):
        root = bank.hip(n) - state.offsets[:, 0]
        return state._replace(positions=rf.forward_kinematics(
            state.offsets, root, state.rotations)), None  # fmt: skip

    parts = {"all": list(range(22)), "lower": rf.LOWER_JOINTS, "upper": rf.UPPER_ROTATED}
    out = {f"mpjpe_{k}": rollout_error(step, bank, grid, mask, j) for k, j in parts.items()}
    out.update(
        {f"frozen_{k}": rollout_error(frozen, bank, grid, mask, j) for k, j in parts.items()}
    )
    return out


def export_restoration(models: RestorationModels, config, stats, out_dir: Path, meta: dict):
    """Export the four inference networks (decoders + samplers) as ONNX + sidecars."""
    out_dir = Path(out_dir)
    b, c = 2, config
    z = torch.zeros(b, c.latent)
    low = torch.zeros(b, rf.LOWER_FRAME_DIM)
    up = torch.zeros(b, rf.UPPER_FRAME_DIM)
    ipm = torch.zeros(b, rf.IPM_DIM)
    specs = {
        "lower_decoder": (models.lower.decoder, {"z": z, "lower_frame": low}, ["delta"]),
        "lower_sampler": (models.lower_sampler, {"lower_frame": low, "ipm": ipm}, ["z"]),
        "upper_decoder": (
            models.upper.decoder, {"z": z, "upper_frame": up, "lower_next": low}, ["delta"]),
        "upper_sampler": (
            models.upper_sampler, {"upper_frame": up, "lower_next": low, "ipm": ipm}, ["z"]),
    }  # fmt: skip
    paths = {}
    for role, (module, inputs, outputs) in specs.items():
        role_meta = {"role": role, **meta, "statistics": stats, "config": dataclasses.asdict(c)}
        paths[role] = export_onnx(module, inputs, outputs, out_dir / MODEL_FILES[role], role_meta)
    return paths


IPM_SOURCES = ("recorded", "rollouts", "both")


def fit_restoration(fit_trials, val_trials, config: RestorationConfig, log=print,
                    rollouts=None):  # fmt: skip
    """Train the four restoration networks on ``fit_trials`` (every person of every trial),
    choosing each stage's epoch on ``val_trials``. ``rollouts``: the trained physics' IPM
    states of every fit and validation trial (``train_ipm.ipm_rollouts``), needed unless
    ``config.ipm_source`` is "recorded". Returns (models, report): report has
    ``validation`` (see ``evaluate_restoration``; always driven by the recorded IPM), per-stage
    ``stages`` histories, the standardisation ``statistics`` and ``seconds``."""
    if config.ipm_source not in IPM_SOURCES:
        raise ValueError(f"ipm_source must be one of {IPM_SOURCES}, got {config.ipm_source!r}")
    if config.ipm_source != "recorded" and rollouts is None:
        raise ValueError(f"ipm_source={config.ipm_source!r} needs the IPM rollouts")
    torch.manual_seed(config.seed)
    torch.set_num_threads(config.threads)
    t0 = time.perf_counter()
    recorded = config.ipm_source != "rollouts"
    driven = None if config.ipm_source == "recorded" else rollouts
    fit = build_bank(fit_trials, driven, recorded)
    val = build_bank(val_trials, driven, recorded)
    report_val = val if config.ipm_source == "recorded" else build_bank(val_trials)
    stats = compute_stats(fit)
    weights = LossWeights(
        config.rotation_weight,
        config.position_weight,
        config.kl_weight,
        config.latent_match_weight,
        stats["loss_scale"],
        config.squared_loss,
    )
    models = build_models(config, stats)
    log(
        f"[restoration] {len(fit.names)} fit sequences ({fit.num_frames} frames), "
        f"{len(val.names)} validation sequences ({val.num_frames} frames)"
    )
    stages, share = {}, 0.0
    cost = {s: c * (config.cvae_epochs if s.endswith("cvae") else config.sampler_epochs)
            for s, c in STAGE_COST.items()}  # fmt: skip
    for stage in STAGES:
        share += cost[stage] / sum(cost.values())
        deadline = None if config.time_budget_s is None else t0 + share * config.time_budget_s
        stages[stage] = _train_stage(stage, models, fit, val, weights, config, log, t0, deadline)
    validation = evaluate_restoration(models, report_val, weights)
    log(
        "[restoration] validation (GT IPM, from frame 0): "
        + ", ".join(f"{k} {v * 100:.2f} cm" for k, v in validation.items())
    )
    report = {
        "validation": validation,
        "stages": stages,
        "statistics": stats,
        "fit_sequences": len(fit.names),
        "val_trials": [t.name for t in val_trials],
        "seconds": time.perf_counter() - t0,
    }
    return models, report


def train_restoration(
    fit_trials, val_trials, config: RestorationConfig, out_dir, log=print, data_dir=None,
    rollouts=None,
) -> dict:  # fmt: skip
    """Train (``fit_restoration``; ``rollouts`` as there) and export the restoration
    networks to ``out_dir``.

    Returns a JSON-ready summary: ``validation`` MPJPE (m) of GT-IPM-driven restoration
    from frame 0 (and the frozen-pose reference), per-stage ``stages`` (best epoch, best
    validation MPJPE, history), exported ``paths`` and ``seconds``.
    """
    t0 = time.perf_counter()
    models, report = fit_restoration(fit_trials, val_trials, config, log, rollouts)
    paths = export_trained(models, report, config, out_dir, data_dir)
    seconds = time.perf_counter() - t0
    log(f"[restoration] exported {len(paths)} networks to {out_dir} in {seconds:.0f} s")
    return {
        "validation": report["validation"],
        "stages": report["stages"],
        "paths": {k: str(v) for k, v in paths.items()},
        "seconds": seconds,
    }


def export_trained(models, report: dict, config, out_dir, data_dir=None) -> dict[str, Path]:
    """Export the result of ``fit_restoration`` with one fresh ``run_id`` for the four files."""
    meta = {
        "feature_version": rf.FEATURE_VERSION,
        "run_id": uuid.uuid4().hex,
        "validation": report["validation"],
        "fit_sequences": report["fit_sequences"],
        "val_trials": report["val_trials"],
        "data_hash": data_hash(data_dir) if data_dir is not None else "unknown",
    }
    return export_restoration(models, config, report["statistics"], Path(out_dir), meta)


def main(argv=None) -> dict:
    from ..data import load_trials, resolve_data_dir
    from .splits import carve_validation

    parser = argparse.ArgumentParser(description="Train the LDP skeleton restoration networks.")
    parser.add_argument("--data", default=None, help="FZJ Push data folder (default: LDP_DATA)")
    parser.add_argument("--out", required=True, help="output folder for the ONNX files")
    parser.add_argument("--smoke", action="store_true", help="tiny run for testing")
    parser.add_argument("--ipm-source", choices=IPM_SOURCES, help="default: the config's")
    parser.add_argument("--ipm-from", help="model set whose IPM rolls out the trials "
                        "(needed unless --ipm-source recorded)")  # fmt: skip
    args = parser.parse_args(argv)
    data_dir = resolve_data_dir(args.data)
    config = RestorationConfig.smoke() if args.smoke else RestorationConfig()
    if args.ipm_source:
        config = dataclasses.replace(config, ipm_source=args.ipm_source)
    if config.ipm_source != "recorded" and not args.ipm_from:
        parser.error(f"--ipm-source {config.ipm_source} needs --ipm-from MODEL_DIR")
    fit, val = [], []
    for scenario in ("single", "group"):
        f, v = carve_validation(load_trials(data_dir, scenario, "train"))
        fit += f
        val += v
    rollouts = None
    if config.ipm_source != "recorded":
        from ..runtime.predictor import load_predictor

        predictor = load_predictor(args.ipm_from, foot_contact=False)
        rollouts = {t.name: predictor.rollout_trial(t)[:2] for t in fit + val}
    summary = train_restoration(fit, val, config, args.out, data_dir=data_dir, rollouts=rollouts)
    return {k: summary[k] for k in ("validation", "seconds", "paths")}


if __name__ == "__main__":
    main()
