"""Torch networks of skeleton restoration (spec §6), MotionVAE style.

* ``CVAEEncoder``: MLP (ELU) of [target delta, condition] -> latent mean and log-variance.
* ``MoEDecoder``: mixture of experts. A gate MLP (two 64-wide ELU layers, softmax) of
  [z, condition] gives K blending weights; each of the three decoder layers is the
  gate-weighted sum of K expert linear layers (equivalent to blending the experts' weights,
  as in MANN/MotionVAE) and receives z again concatenated to its input.
* ``LatentSampler``: MLP (ELU) of [current part frame, (lower next,) IPM feature] -> z
  (the latent mean; inference uses it as is, deterministic).

Every network standardises its inputs with training statistics held as buffers, and the
decoder de-standardises its output, so exported ONNX graphs take and return raw
features (shapes and meanings in ``ldp_core.runtime.restoration_features``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn


class Standardizer(nn.Module):
    """``(x - mean) / std`` (forward) and its inverse, with statistics as buffers (D,)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    def set_stats(self, mean: np.ndarray, std: np.ndarray) -> None:
        if np.shape(mean) != tuple(self.mean.shape) or np.shape(std) != tuple(self.std.shape):
            raise ValueError(f"statistics of shape {np.shape(mean)}, expected {self.mean.shape}")
        self.mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.std.copy_(torch.as_tensor(std, dtype=torch.float32))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std

    def inverse(self, y: torch.Tensor) -> torch.Tensor:
        return y * self.std + self.mean


def mlp(sizes: Sequence[int], final_scale: float = 1.0) -> nn.Sequential:
    """Linear layers with ELU between them; the last layer's weights scaled by final_scale."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(nn.ELU())
    with torch.no_grad():
        layers[-1].weight.mul_(final_scale)
        layers[-1].bias.mul_(final_scale)
    return nn.Sequential(*layers)


class ExpertLayer(nn.Module):
    """K linear experts in one matrix: x (B, in), gate (B, K) -> (B, out)."""

    def __init__(self, dim_in: int, dim_out: int, experts: int, scale: float = 1.0) -> None:
        super().__init__()
        bound = scale / math.sqrt(dim_in)
        self.experts, self.dim_out = experts, dim_out
        self.weight = nn.Parameter(torch.empty(dim_in, experts * dim_out).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(experts * dim_out).uniform_(-bound, bound))

    def forward(self, x: torch.Tensor, gate: torch.Tensor) -> torch.Tensor:
        y = (x @ self.weight + self.bias).reshape(-1, self.experts, self.dim_out)
        return (gate.unsqueeze(-1) * y).sum(dim=1)


class MoEDecoder(nn.Module):
    """p(next part rotations | z, condition): forward(z (B, latent), *conditions) -> delta.

    conditions: the part's current frame (and, for the upper body, the lower body of the
    next frame), concatenated then standardised; returns the raw 6-D rotation change.
    """

    def __init__(
        self,
        cond_dim: int,
        out_dim: int,
        latent: int = 64,
        hidden: int = 256,
        experts: int = 4,
        gate_hidden: int = 64,
    ) -> None:
        super().__init__()
        self.cond_norm = Standardizer(cond_dim)
        self.out_norm = Standardizer(out_dim)
        self.gate = mlp([latent + cond_dim, gate_hidden, gate_hidden, experts])
        self.layers = nn.ModuleList(
            [
                ExpertLayer(latent + cond_dim, hidden, experts),
                ExpertLayer(latent + hidden, hidden, experts),
                # Small last layer: an untrained decoder predicts the mean change, so early
                # rollouts stay close to the data.
                ExpertLayer(latent + hidden, out_dim, experts, scale=0.1),
            ]
        )
        self.act = nn.ELU()

    def forward(self, z: torch.Tensor, *conditions: torch.Tensor) -> torch.Tensor:
        c = self.cond_norm(torch.cat(conditions, dim=-1))
        gate = torch.softmax(self.gate(torch.cat([z, c], dim=-1)), dim=-1)
        h = c
        for i, layer in enumerate(self.layers):
            h = layer(torch.cat([z, h], dim=-1), gate)
            if i < len(self.layers) - 1:
                h = self.act(h)
        return self.out_norm.inverse(h)


class CVAEEncoder(nn.Module):
    """q(z | target, condition): forward(target delta (B, out), *conditions) -> (mu, logvar)."""

    def __init__(self, cond_dim: int, out_dim: int, latent: int = 64, hidden: int = 256) -> None:
        super().__init__()
        self.cond_norm = Standardizer(cond_dim)
        self.target_norm = Standardizer(out_dim)
        self.net = mlp([cond_dim + out_dim, hidden, hidden, 2 * latent])
        self.latent = latent

    def forward(self, target: torch.Tensor, *conditions: torch.Tensor):
        x = torch.cat([self.target_norm(target), self.cond_norm(torch.cat(conditions, -1))], -1)
        out = self.net(x)
        return out[:, : self.latent], out[:, self.latent :].clamp(-12.0, 6.0)


class LatentSampler(nn.Module):
    """Latent code from the current part frame and the IPM: forward(*inputs) -> z (B, latent)."""

    def __init__(self, in_dim: int, latent: int = 64, hidden: int = 256) -> None:
        super().__init__()
        self.in_norm = Standardizer(in_dim)
        self.net = mlp([in_dim, hidden, hidden, latent])

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        return self.net(self.in_norm(torch.cat(inputs, dim=-1)))


class CVAE(nn.Module):
    """Encoder + decoder of one body part (the encoder is used in training only)."""

    def __init__(
        self, cond_dim: int, out_dim: int, latent: int, hidden: int, experts: int, gate_hidden: int
    ) -> None:
        super().__init__()
        self.encoder = CVAEEncoder(cond_dim, out_dim, latent, hidden)
        self.decoder = MoEDecoder(cond_dim, out_dim, latent, hidden, experts, gate_hidden)

    def set_stats(self, cond_mean, cond_std, out_mean, out_std) -> None:
        for norm in (self.encoder.cond_norm, self.decoder.cond_norm):
            norm.set_stats(cond_mean, cond_std)
        for norm in (self.encoder.target_norm, self.decoder.out_norm):
            norm.set_stats(out_mean, out_std)


def kl_divergence(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(q || N(0, I)) per sample, summed over latent dims: (B, L) -> (B,)."""
    return 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar).sum(dim=-1)
