"""Training of the learned IPM forces through differentiable rollouts (spec §5, §6).

Stage ``single``: LSTM self-force, rod-length MLP and friction μ on single-person
trials. Stage ``group``: interaction MLP pre-trained on the data's derived
``interaction_force``, then everything fine-tuned through group rollouts. The loss is
the paper's Eq. 18 (L1 on x, y, θ, φ, ẋ, ẏ, θ̇ plus λ·|φ̇|) plus an L1 term on the
hip point, which is what the pose metrics see. A horizon curriculum grows the rollout
length; the checkpoint with the best validation hip error is kept.
"""

from __future__ import annotations

import contextlib
import copy
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from ..physics.inputs import TrialBatch, batch_trials
from ..physics.mapping import pendulum_to_hip
from ..physics.rollout import PhysicsConfig, RolloutInput, rollout
from .ipm_model import SELF_SCALE, IPMNets, TorchLearnedForces


@dataclass(frozen=True)
class IPMTrainConfig:
    """Optimisation of one IPM stage (paper: Adam, lr 3e-4)."""

    lr: float = 3e-4
    final_lr_fraction: float = 0.1  # linear decay to this fraction of lr
    weight_decay: float = 0.0  # AdamW decoupled weight decay
    iterations: int = 400
    batch_size: int = 16
    horizons: tuple[int, ...] = (30, 60, 200)  # curriculum: rollout frames per third
    state_weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)  # x, y, θ, φ
    velocity_weights: tuple[float, ...] = (0.1, 0.1, 0.1, 0.03)  # ẋ, ẏ, θ̇, λ·φ̇ (λ = 0.3)
    hip_weight: float = 1.0
    grad_clip: float = 1.0
    validate_every: int = 25
    # Left–right mirrored copies of the fit trials: off, worse on validation
    # (scripts/studies/ablate_ipm.py, docs/ablation_ipm.json).
    mirror: bool = False
    #: Checkpoint score = validation hipADE + select_fde_weight · hipFDE (m); 0 = hipADE
    #: alone (the shipped runs).
    select_fde_weight: float = 0.0
    #: σ of Gaussian noise on the six state features ``[θ, φ, ẋ, ẏ, θ̇, φ̇]`` the self-force
    #: LSTM and the rod MLP see during training steps, in units of their input scale
    #: (``ipm_model.SELF_SCALE``: 0.05 → 0.005 rad, 0.05 m/s and rad/s); 0 = off. The
    #: physics state is never perturbed, validation rollouts see clean inputs. Chosen by
    #: k-fold cross-validation (docs/TRAINING.md, "k-fold cross-validation").
    input_noise: float = 0.0
    #: > 0: a fixed stop instead of a validation choice. Training follows the schedule of
    #: ``iterations`` (curriculum thirds, learning-rate decay) but ends at this iteration and
    #: keeps its weights whatever the validation says (validation, if any, is only logged;
    #: ``val`` may be empty). Chosen on the k-fold curves (docs/TRAINING.md).
    stop_iteration: int = 0
    #: With ``stop_iteration``: > 0 keeps the uniform average of the weights after every
    #: iteration from this one to the stop (stochastic weight averaging) instead of the last.
    average_from: int = 0
    seed: int = 0
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)

    def __post_init__(self) -> None:
        if not 0 <= self.stop_iteration <= self.iterations:
            raise ValueError(f"the stop iteration {self.stop_iteration} must be in 0 … "
                             f"{self.iterations} (the schedule's iterations)")  # fmt: skip
        if self.average_from and not 0 < self.average_from <= self.stop_iteration:
            raise ValueError(f"averaging from iteration {self.average_from} needs a stop "
                             f"iteration at or after it (got {self.stop_iteration})")  # fmt: skip


def to_torch(batch: TrialBatch) -> TrialBatch:
    """Convert a numpy batch to float32 tensors (no gradients)."""

    def conv(a):
        return torch.as_tensor(np.asarray(a), dtype=torch.float32)

    inputs = RolloutInput(*(None if a is None else conv(a) for a in batch.inputs))
    return TrialBatch(
        inputs, conv(batch.q_true), conv(batch.qd_true), conv(batch.rod_true),
        conv(batch.cart_height), torch.as_tensor(batch.valid), torch.as_tensor(batch.lengths),
    )  # fmt: skip


def mirror_batch(batch: TrialBatch) -> TrialBatch:
    """Left–right mirror image (y → −y, φ → −φ, and the same for F_y, τ_φ): people are
    about symmetric, so this doubles the training data for the IPM forces."""
    flip = np.array([1.0, -1.0, 1.0, -1.0])
    inp = batch.inputs
    inputs = inp._replace(q0=inp.q0 * flip, qd0=inp.qd0 * flip, push=inp.push * flip)
    return batch._replace(inputs=inputs, q_true=batch.q_true * flip, qd_true=batch.qd_true * flip)


def frame_mask(batch: TrialBatch, horizon: int):
    """(B, N, H+1) 1 on real, predicted frames (frame 0 excluded) of real people."""
    valid = batch.valid[:, : horizon + 1].clone()
    valid[:, 0] = False
    return valid[:, None, :].float() * batch.inputs.present[..., None]


def rollout_loss(nets: IPMNets, batch: TrialBatch, horizon: int, cfg: IPMTrainConfig):
    """Mean weighted L1 over the first ``horizon`` predicted frames; returns (loss, hip_err)."""
    steps = min(horizon, batch.q_true.shape[2] - 1)
    out = rollout(batch.inputs, steps, TorchLearnedForces(nets), cfg.physics)
    q_t, qd_t = batch.q_true[:, :, : steps + 1], batch.qd_true[:, :, : steps + 1]
    mask = frame_mask(batch, steps)
    sw = torch.tensor(cfg.state_weights)
    vw = torch.tensor(cfg.velocity_weights)
    per = (torch.abs(out.q - q_t) * sw).sum(-1) + (torch.abs(out.qd - qd_t) * vw).sum(-1)
    h = batch.cart_height[..., None]
    hip = pendulum_to_hip(out.q, out.rod, h)
    hip_t = pendulum_to_hip(q_t, batch.rod_true[:, :, : steps + 1], h)
    hip_err = torch.linalg.norm(hip - hip_t, dim=-1)
    per = per + cfg.hip_weight * torch.abs(hip - hip_t).sum(-1)
    denom = mask.sum().clamp(min=1.0)
    return (per * mask).sum() / denom, (hip_err * mask).sum() / denom


@torch.no_grad()
def validation_hip_error(nets: IPMNets, batch: TrialBatch, cfg: IPMTrainConfig) -> float:
    """Mean hip error (m) of full rollouts over all person-frames of the batch."""
    return validation_errors(nets, batch, cfg)[0]


@torch.no_grad()
def validation_errors(nets: IPMNets, batch: TrialBatch, cfg: IPMTrainConfig):
    """(hipADE, hipFDE) in m of full rollouts of the batch: the hip error pooled over all
    predicted person-frames, and over every real person's last frame."""
    steps = batch.q_true.shape[2] - 1
    out = rollout(batch.inputs, steps, TorchLearnedForces(nets), cfg.physics)
    h = batch.cart_height[..., None]
    hip = pendulum_to_hip(out.q, out.rod, h)
    hip_t = pendulum_to_hip(batch.q_true, batch.rod_true, h)
    err = torch.linalg.norm(hip - hip_t, dim=-1)  # (B, N, T)
    mask = frame_mask(batch, steps)
    ade = (err * mask).sum() / mask.sum().clamp(min=1.0)
    last = (batch.lengths.long() - 1).clamp(min=0)
    final = err.gather(2, last[:, None, None].expand(-1, err.shape[1], 1))[..., 0]
    present = batch.inputs.present.float()
    fde = (final * present).sum() / present.sum().clamp(min=1.0)
    return float(ade), float(fde)


@torch.no_grad()
def ipm_rollouts(nets: IPMNets, trials, physics: PhysicsConfig) -> dict:
    """Full IPM rollouts of ``trials`` with the trained ``nets``, from frame 0 as in the
    evaluation protocol: ``{trial name: (q (N, T, 4), rod (N, T))}`` float64 numpy, the
    states that restoration trained on rollouts sees (``restoration_data.build_bank``)."""
    out = {}
    for trial in trials:
        batch = to_torch(batch_trials([trial]))
        result = rollout(batch.inputs, trial.num_frames - 1, TorchLearnedForces(nets), physics)
        n = trial.num_people
        out[trial.name] = (
            result.q[0, :n].double().numpy(),
            result.rod[0, :n].double().numpy(),
        )
    return out


def _horizon(cfg: IPMTrainConfig, it: int) -> int:
    k = min(len(cfg.horizons) - 1, it * len(cfg.horizons) // max(cfg.iterations, 1))
    return cfg.horizons[k]


@contextlib.contextmanager
def input_noise(nets: IPMNets, sigma: float):
    """While active, Gaussian noise on the six state features ``[θ, φ, ẋ, ẏ, θ̇, φ̇]``
    (features 0-5: rad, m/s, rad/s) of every self-force LSTM and rod-MLP call, σ ·
    ``SELF_SCALE`` per feature, drawn anew each call from torch's generator; only where
    gradients are on (training steps; validation rollouts run under ``no_grad``)."""
    if sigma <= 0:
        yield
        return
    scale = sigma * torch.tensor(SELF_SCALE[:6])

    def hook(module, args):
        if not torch.is_grad_enabled():
            return None
        features, *rest = args
        noise = torch.randn(features.shape[0], 6) * scale
        return (torch.cat([features[:, :6] + noise, features[:, 6:]], dim=-1), *rest)

    handles = [nets.self_force.register_forward_pre_hook(hook),
               nets.rod.register_forward_pre_hook(hook)]  # fmt: skip
    try:
        yield
    finally:
        for handle in handles:
            handle.remove()


def train_rollouts(nets: IPMNets, fit, val, cfg: IPMTrainConfig, params=None, log=print,
                   tag: str = "ipm") -> dict:  # fmt: skip
    """Fit ``nets`` by backpropagating through rollouts of ``fit`` trials (with
    ``cfg.input_noise`` on the networks' state inputs); keep the best validation
    checkpoint, or with ``cfg.stop_iteration`` the weights at the stop (their average from
    ``cfg.average_from``), loaded into ``nets`` on return. Returns a history dict
    (``best_val_hip`` None when there were no validation trials)."""
    with input_noise(nets, cfg.input_noise):
        return _train_rollouts(nets, fit, val, cfg, params, log, tag)


def _train_rollouts(nets: IPMNets, fit, val, cfg: IPMTrainConfig, params, log, tag) -> dict:
    rng = np.random.default_rng(cfg.seed)
    torch.manual_seed(cfg.seed)
    params = list(nets.parameters()) if params is None else list(params)
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    decay = torch.optim.lr_scheduler.LinearLR(
        opt, 1.0, cfg.final_lr_fraction, total_iters=max(cfg.iterations, 1)
    )
    fixed = cfg.stop_iteration > 0
    last = cfg.stop_iteration if fixed else cfg.iterations
    val_batch = to_torch(batch_trials(val)) if val else None
    history = {"val_hip": [], "val_fde": [], "loss": []}
    # best = (validation hipADE, iteration, weights, checkpoint score)
    best = (float("nan"), 0, None, float("inf"))
    if val_batch is not None:
        ade, fde = validation_errors(nets, val_batch, cfg)
        history["val_hip"].append((0, ade))
        history["val_fde"].append((0, fde))
        best = (ade, 0, copy.deepcopy(nets.state_dict()), ade + cfg.select_fde_weight * fde)
        log(f"[{tag}] start: validation hip error {ade:.4f} m")
    elif not fixed:
        raise ValueError("train_rollouts: validation trials are needed to choose a checkpoint "
                         "(or set stop_iteration)")  # fmt: skip
    else:
        log(f"[{tag}] start: no validation trials, fixed stop at iteration {last}")
    average, averaged = None, 0
    start = time.time()
    # Trials of similar length share a batch, so little compute is spent on padding.
    order = sorted(range(len(fit)), key=lambda i: fit[i].num_frames)
    chunks = [order[i : i + cfg.batch_size] for i in range(0, len(order), cfg.batch_size)]
    batches = [batch_trials([fit[i] for i in c]) for c in chunks]
    if cfg.mirror:
        batches += [mirror_batch(b) for b in batches]
    batches = [to_torch(b) for b in batches]
    for it in range(1, last + 1):
        batch = batches[rng.integers(len(batches))]
        loss, hip = rollout_loss(nets, batch, _horizon(cfg, it), cfg)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, cfg.grad_clip)
        opt.step()
        decay.step()
        history["loss"].append(float(loss.detach()))
        if cfg.average_from and it >= cfg.average_from:
            average, averaged = _running_mean(average, nets.state_dict(), averaged)
        if it % cfg.validate_every == 0 or it == last:
            text = ""
            if val_batch is not None:
                v, fde = validation_errors(nets, val_batch, cfg)
                history["val_hip"].append((it, v))
                history["val_fde"].append((it, fde))
                score = v + cfg.select_fde_weight * fde
                if not fixed and score < best[3]:
                    best = (v, it, copy.deepcopy(nets.state_dict()), score)
                text = f"val hip {v:.4f} fde {fde:.4f} "
                if not fixed:
                    text += f"(best {best[0]:.4f} @ {best[1]}) "
            log(
                f"[{tag}] it {it}/{cfg.iterations} horizon {_horizon(cfg, it)} "
                f"loss {history['loss'][-1]:.4f} train hip {float(hip.detach()):.4f} "
                f"{text}{time.time() - start:.0f}s"
            )
    if fixed:
        if average is not None:
            nets.load_state_dict(average)
            log(f"[{tag}] kept the average of the weights of iterations "
                f"{cfg.average_from}-{last}")  # fmt: skip
        v = None  # no validation trials: no validation number
        if val_batch is not None:
            v, fde = validation_errors(nets, val_batch, cfg)
            log(f"[{tag}] kept weights at the stop ({last}): val hip {v:.4f} fde {fde:.4f}")
        best = (v, last, None, None)
    else:
        nets.load_state_dict(best[2])
    history.update(best_val_hip=best[0], best_iteration=best[1], seconds=time.time() - start)
    return history


def _running_mean(average: dict | None, state: dict, count: int) -> tuple[dict, int]:
    """The uniform mean of ``count`` state dicts updated with ``state`` (a copy the first
    time; floating tensors only, others keep the latest)."""
    if average is None:
        return copy.deepcopy(state), 1
    count += 1
    for key, value in state.items():
        if value.is_floating_point():
            average[key] += (value - average[key]) / count
        else:
            average[key] = value.clone()
    return average, count
