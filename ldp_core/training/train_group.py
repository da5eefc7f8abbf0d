"""Group stage helpers: pre-training the interaction MLP (spec §5).

The group stage (``pipeline.train_all``) works on a copy of the single-person model:

1. Pre-training (optional, off by default: ``TrainConfig.pretrain_iterations = 0``): the
   interaction MLP's summed pair forces regress the data's derived ``interaction_force``
   minus the analytic interaction, on recorded IPM states (``pretrain_interaction``).
2. Rollout fine-tuning of the *whole* copy (LSTM self-force, rod MLP, μ and interaction
   MLP) through full group rollouts (``train_ipm.train_rollouts``), so every gradient
   flows through the physics. On validation this beat training the interaction MLP
   alone (``docs/ablation_ipm.json``); single people keep the uncopied model.

Forces in N and N·m, positions in m, 60 Hz.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from ..data import load_group_forces
from ..physics.forces import interaction_features, interaction_torques, neighbours, repulsion
from ..physics.inputs import trial_pendulum
from ..physics.mapping import backward_velocities
from ..physics.rollout import PhysicsConfig
from .ipm_model import IPMNets


def pretraining_pairs(data_dir, trials, physics: PhysicsConfig):
    """Per-frame group states and MLP targets: features (F, N, N, 10), mask (F, N, N),
    target (F, N, 4) = derived interaction force − analytic interaction (N, N·m)."""
    feats, masks, targets = [], [], []
    for trial in trials:
        pend = trial_pendulum(trial)
        q = pend.q.transpose(1, 0, 2)[:-1]  # (T−1, N, 4)
        qd = backward_velocities(pend.q).transpose(1, 0, 2)[:-1]
        derived = load_group_forces(data_dir, trial)["interaction_force"].transpose(1, 0, 2)
        mask = neighbours(q)
        analytic = interaction_torques(q, mask)
        if physics.use_repulsion:
            analytic = analytic + repulsion(q, qd, mask, physics.dt, gated=physics.gated_repulsion)
        feats.append(interaction_features(q, qd))
        masks.append(mask)
        targets.append(derived - analytic)
    if not feats:
        raise ValueError("pretraining needs at least one group trial")
    n = max(f.shape[1] for f in feats)

    def pad(a, axes):
        width = [(0, 0)] * a.ndim
        for ax in axes:
            width[ax] = (0, n - a.shape[ax])
        return np.pad(a, width)

    return (
        torch.tensor(np.concatenate([pad(f, (1, 2)) for f in feats]), dtype=torch.float32),
        torch.tensor(np.concatenate([pad(m, (1, 2)) for m in masks]), dtype=torch.float32),
        torch.tensor(np.concatenate([pad(t, (1,)) for t in targets]), dtype=torch.float32),
    )


def pretrain_interaction(nets: IPMNets, data_dir, fit, val, physics: PhysicsConfig,
                         iterations: int = 300, lr: float = 1e-3, batch: int = 256,
                         seed: int = 0, log=print) -> dict:  # fmt: skip
    """Regress the derived interaction force (Huber loss, force units /100).

    Off by default (``iterations = 0``): on the validation trials it made group rollouts
    worse (``scripts/studies/ablate_ipm.py``, docs/ablation_ipm.json); the derived force is a
    residual of unknown recipe that the MLP barely fits.
    """
    if iterations <= 0:
        return {"skipped": True}
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    data = pretraining_pairs(data_dir, fit, physics)
    val_data = pretraining_pairs(data_dir, val, physics)
    opt = torch.optim.Adam(nets.interaction.parameters(), lr=lr)
    start = time.time()

    def loss_of(feats, mask, target):
        pair = nets.interaction(feats.reshape(-1, 10)).reshape(*feats.shape[:-1], 4)
        pred = (mask[..., None] * pair).sum(-2)
        return torch.nn.functional.huber_loss(pred / 100.0, target / 100.0)

    with torch.no_grad():
        first = float(loss_of(*val_data))
    for it in range(1, iterations + 1):
        idx = torch.as_tensor(rng.integers(0, data[0].shape[0], batch))
        loss = loss_of(data[0][idx], data[1][idx], data[2][idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
        if it % 100 == 0 or it == iterations:
            with torch.no_grad():
                v = float(loss_of(*val_data))
            log(f"[pretrain] it {it}/{iterations} loss {float(loss.detach()):.4f} "
                f"val {v:.4f} (start {first:.4f}) {time.time() - start:.0f}s")  # fmt: skip
    return {"val_loss_start": first, "val_loss": v, "seconds": time.time() - start}
