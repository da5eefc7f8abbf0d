"""One-frame steps of each restoration training stage, their losses, and rollouts.

A step maps a PoseState at flat bank frames ``i`` to the next frames ``n = i + 1``:
``step(state, i, n) -> (next state, loss)``, loss a scalar tensor (mean over the batch).
Losses are squared errors summed over the part's 6-D rotation entries and joint
coordinates, each divided by the RMS one-frame change of that quantity in the fit data
(so "1" = one typical frame of motion), plus the stage's latent term.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from ..runtime import restoration_features as rf
from .restoration import CVAE, LatentSampler, kl_divergence
from .restoration_data import SequenceBank, lower_target, upper_target

Step = Callable[[rf.PoseState, torch.Tensor, torch.Tensor], tuple[rf.PoseState, torch.Tensor]]
ALL_JOINTS = list(range(22))


@dataclass
class RestorationModels:
    """The two CVAEs (encoder used in training only) and the two latent samplers."""

    lower: CVAE
    upper: CVAE
    lower_sampler: LatentSampler
    upper_sampler: LatentSampler

    def modules(self) -> dict[str, torch.nn.Module]:
        return {
            "lower": self.lower,
            "upper": self.upper,
            "lower_sampler": self.lower_sampler,
            "upper_sampler": self.upper_sampler,
        }

    def networks(self) -> rf.Networks:
        """The inference networks as callables for ``rf.restoration_step``."""
        return rf.Networks(
            self.lower_sampler, self.lower.decoder, self.upper_sampler, self.upper.decoder
        )


@dataclass(frozen=True)
class LossWeights:
    rotation: float
    position: float
    kl: float
    latent_match: float
    scales: dict  # compute_stats(...)["loss_scale"]
    squared: bool = True


def _part_loss(new: rf.PoseState, bank: SequenceBank, n, part: str, w: LossWeights):
    if part == "lower":
        rot_joints, pos_joints = rf.LOWER_JOINTS, rf.LOWER_JOINTS
    else:
        rot_joints, pos_joints = rf.UPPER_ROTATED, rf.UPPER_ROTATED
    gt_rot = bank.rotations[n][:, rot_joints]
    rot_err = rf.matrix_to_6d(new.rotations[:, rot_joints]) - rf.matrix_to_6d(gt_rot)
    pos_err = new.positions[:, pos_joints] - bank.positions[n][:, pos_joints]
    rot_scale, pos_scale = w.scales[f"{part}_rotation"], w.scales[f"{part}_position"]
    if w.squared:
        rot = rot_err.pow(2).flatten(1).sum(-1) / rot_scale**2
        pos = pos_err.pow(2).flatten(1).sum(-1) / pos_scale**2
    else:  # per-joint Euclidean errors, like MPJPE (eps keeps the gradient finite at 0)
        rot = (rot_err.pow(2).sum(-1) + 1e-12).sqrt().sum(-1) / rot_scale
        pos = (pos_err.pow(2).sum(-1) + 1e-12).sqrt().sum(-1) / pos_scale
    return (w.rotation * rot + w.position * pos).mean()


def _latent(mu, logvar, sample: bool, gen):
    if not sample:
        return mu
    return mu + torch.randn(mu.shape, generator=gen) * (0.5 * logvar).exp()


def make_step(
    stage: str,
    models: RestorationModels,
    bank: SequenceBank,
    w: LossWeights,
    sample: bool = True,
    gen: torch.Generator | None = None,
) -> Step:
    """The step of ``stage``: 'lower_cvae' | 'lower_sampler' | 'upper_cvae' |
    'upper_sampler' | 'full' (inference, no loss). ``sample``: draw z from the posterior
    (CVAE training) instead of using its mean (validation)."""

    def ipm(state, i, n):
        return rf.ipm_features(state, bank.q[i], bank.rod[i], bank.q[n], bank.rod[n])

    def lower_cvae(state, i, n):
        low = rf.lower_frame(state)
        mu, logvar = models.lower.encoder(lower_target(state, bank.rotations[n]), low)
        delta = models.lower.decoder(_latent(mu, logvar, sample, gen), low)
        new = rf.apply_lower(state, delta, bank.hip(n))
        kl = kl_divergence(mu, logvar).mean()
        return new, _part_loss(new, bank, n, "lower", w) + w.kl * kl

    def lower_sampler(state, i, n):
        low = rf.lower_frame(state)
        z = models.lower_sampler(low, ipm(state, i, n))
        new = rf.apply_lower(state, models.lower.decoder(z, low), bank.hip(n))
        with torch.no_grad():
            mu, _ = models.lower.encoder(lower_target(state, bank.rotations[n]), low)
        match = (z - mu).pow(2).sum(-1).mean()
        return new, _part_loss(new, bank, n, "lower", w) + w.latent_match * match

    def upper_cvae(state, i, n):
        # Teacher forcing of the lower body: the recorded lower body of the next frame.
        rot_n = bank.rotations[n]
        mid = rf.place_lower(state, rot_n[:, 0], rot_n[:, rf.LEG_JOINTS], bank.hip(n))
        up, low_next = rf.upper_frame(state), rf.lower_frame(mid)
        mu, logvar = models.upper.encoder(upper_target(state, rot_n), up, low_next)
        delta = models.upper.decoder(_latent(mu, logvar, sample, gen), up, low_next)
        new = rf.apply_upper(mid, rf.upper_rotations_6d(state), delta)
        kl = kl_divergence(mu, logvar).mean()
        return new, _part_loss(new, bank, n, "upper", w) + w.kl * kl

    def upper_sampler(state, i, n):
        feat = ipm(state, i, n)
        with torch.no_grad():  # the lower body does not depend on the upper body's history
            low = rf.lower_frame(state)
            z_low = models.lower_sampler(low, feat)
            mid = rf.apply_lower(state, models.lower.decoder(z_low, low), bank.hip(n))
            low_next = rf.lower_frame(mid)
        up = rf.upper_frame(state)
        z = models.upper_sampler(up, low_next, feat)
        new = rf.apply_upper(
            mid, rf.upper_rotations_6d(state), models.upper.decoder(z, up, low_next)
        )
        with torch.no_grad():
            mu, _ = models.upper.encoder(upper_target(state, bank.rotations[n]), up, low_next)
        match = (z - mu).pow(2).sum(-1).mean()
        return new, _part_loss(new, bank, n, "upper", w) + w.latent_match * match

    def full(state, i, n):
        new = rf.restoration_step(
            state, bank.q[i], bank.rod[i], bank.q[n], bank.rod[n], models.networks()
        )
        return new, torch.zeros(())

    steps = {
        "lower_cvae": lower_cvae,
        "lower_sampler": lower_sampler,
        "upper_cvae": upper_cvae,
        "upper_sampler": upper_sampler,
        "full": full,
    }
    return steps[stage]


def mix_states(use_first: torch.Tensor, a: rf.PoseState, b: rf.PoseState) -> rf.PoseState:
    """Per-sample choice between two states: ``a`` where use_first (B,) is True, else ``b``."""
    out = []
    for x, y in zip(a, b, strict=True):
        mask = use_first.reshape((-1,) + (1,) * (x.dim() - 1))
        out.append(torch.where(mask, x, y))
    return rf.PoseState(*out)


def rollout_windows(
    step: Step,
    bank: SequenceBank,
    starts: torch.Tensor,
    length: int,
    own_probability: float,
    gen: torch.Generator,
) -> torch.Tensor:
    """Mean step loss of rollouts of ``length`` steps from the recorded frames ``starts`` (B,).

    Scheduled sampling: after each step a sample continues from its own prediction with
    probability ``own_probability``, else from the recorded next frame. Gradients flow
    through the whole rollout.
    """
    state = bank.state(starts, bank.previous(starts))
    total = torch.zeros(())
    for k in range(length):
        i = starts + k
        new, loss = step(state, i, i + 1)
        total = total + loss
        if k + 1 < length:
            recorded = bank.state(i + 1, i)
            if own_probability > 0.0:
                own = torch.rand(starts.shape[0], generator=gen) < own_probability
                state = mix_states(own, new, recorded)
            else:
                state = recorded
    return total / length


@torch.no_grad()
def rollout_error(
    step: Step, bank: SequenceBank, grid: torch.Tensor, mask: torch.Tensor, joints=ALL_JOINTS
) -> float:
    """MPJPE (m) over ``joints`` of autoregressive rollouts of whole sequences from their
    frame 0 (grid, mask from ``sequence_grid``), frames 1 … T−1 of all sequences pooled."""
    state = bank.state(grid[:, 0], grid[:, 0])
    total, count = 0.0, 0
    for t in range(grid.shape[1] - 1):
        n = grid[:, t + 1]
        state, _ = step(state, grid[:, t], n)
        err = (state.positions[:, joints] - bank.positions[n][:, joints]).norm(dim=-1).mean(-1)
        valid = mask[:, t + 1]
        total += float(err[valid].sum())
        count += int(valid.sum())
    return total / max(count, 1)


@torch.no_grad()
def restore_torch(models: RestorationModels, offsets, root_position, rotations, q, rod, height):
    """Torch twin of ``Restorer.restore`` (float32): offsets (N, 22, 3), first-frame root
    position (N, 3) and local rotations (N, 22, 3, 3), IPM q (N, T, 4), rod (N, T), cart
    height (N,) -> world joint positions (N, T, 22, 3) m, frame 0 = the given pose."""

    def t(x):
        return torch.as_tensor(np.asarray(x), dtype=torch.float32)

    q, rod = t(q), t(rod)
    state = rf.initial_state(t(offsets), t(root_position), t(rotations), t(height))
    out = [state.positions]
    for k in range(q.shape[1] - 1):
        state = rf.restoration_step(
            state, q[:, k], rod[:, k], q[:, k + 1], rod[:, k + 1], models.networks()
        )
        out.append(state.positions)
    return torch.stack(out, dim=1)
