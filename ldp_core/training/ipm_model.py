"""Learned IPM forces of LDP (spec §5) as torch modules.

* ``SelfForceLSTM``: one LSTM step, ``[θ, φ, ẋ, ẏ, θ̇, φ̇, M]`` → generalized force (N, N, N·m, N·m).
* ``RodLengthMLP``: ``[θ, φ, ẋ, ẏ, θ̇, φ̇, F_self(4), M, l, l₀]`` → Δl (m), |Δl| < 1 cm/frame.
* ``InteractionMLP``: the 10 pair features of ``forces.interaction_features`` → force on n.
* friction μ (N·s/m), positive through a log parameter.

Input scaling lives inside each module (buffers), so the exported ONNX graphs take
raw SI inputs. ``TorchLearnedForces`` adapts the modules to
``ldp_core.physics.rollout.LearnedForces``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from ..physics import constants as K
from ..physics.self_frame import NUM_FEATURES

SELF_SCALE = (0.1, 0.1, 1.0, 1.0, 1.0, 1.0, 100.0)  # rad, rad, m/s, m/s, rad/s, rad/s, kg
FORCE_SCALE = (100.0, 100.0, 100.0, 100.0)  # N, N, N·m, N·m


@dataclass(frozen=True)
class IPMNetConfig:
    """Network sizes (spec §5: LSTM hidden 256, interaction MLP [512, 512])."""

    lstm_hidden: int = 256
    rod_hidden: int = 128
    interaction_hidden: tuple[int, ...] = (512, 512)


def mlp(sizes: list[int], act=nn.ELU) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(act())
    return nn.Sequential(*layers)


def _zero_last(seq: nn.Sequential) -> None:
    """Start as physics only: the learned correction is zero before training."""
    last = [m for m in seq if isinstance(m, nn.Linear)][-1]
    nn.init.zeros_(last.weight)
    nn.init.zeros_(last.bias)


class SelfForceLSTM(nn.Module):
    """One step: features (B, 7), h, c (B, H) → force (B, 4), h, c."""

    def __init__(self, hidden: int = 256):
        super().__init__()
        self.hidden = hidden
        self.cell = nn.LSTMCell(7, hidden)
        self.head = mlp([hidden, 4])
        _zero_last(self.head)
        self.register_buffer("in_scale", torch.tensor(SELF_SCALE))
        self.register_buffer("out_scale", torch.tensor(FORCE_SCALE))

    def forward(self, features, h, c):
        h, c = self.cell(features / self.in_scale, (h, c))
        return self.head(h) * self.out_scale, h, c


class RodLengthMLP(nn.Module):
    """features (B, 13) → Δl (B,) m, bounded by ±ROD_STEP_MAX."""

    def __init__(self, hidden: int = 128):
        super().__init__()
        self.net = mlp([13, hidden, hidden, 1])
        _zero_last(self.net)
        scale = SELF_SCALE[:6] + FORCE_SCALE + (100.0, 1.0, 1.0)
        self.register_buffer("in_scale", torch.tensor(scale))

    def forward(self, features):
        x = features / self.in_scale
        x = torch.cat([x[:, :11], x[:, 11:12] - x[:, 12:13], x[:, 12:13]], dim=-1)
        return K.ROD_STEP_MAX * torch.tanh(self.net(x)[:, 0])


class InteractionMLP(nn.Module):
    """Pair features (B, 10), raw units → correction force on person n (B, 4)."""

    def __init__(self, hidden: tuple[int, ...] = (512, 512)):
        super().__init__()
        self.net = mlp([10, *hidden, 4])
        _zero_last(self.net)
        self.register_buffer("mean", torch.tensor(K.INTERACTION_MEAN))
        self.register_buffer("std", torch.tensor(K.INTERACTION_STD))
        self.register_buffer("out_scale", torch.tensor(FORCE_SCALE))

    def forward(self, features):
        return self.net((features - self.mean) / self.std) * self.out_scale


class IPMNets(nn.Module):
    """All learned IPM parts, shared by every person."""

    def __init__(self, config: IPMNetConfig = IPMNetConfig()):
        super().__init__()
        self.config = config
        self.self_force = SelfForceLSTM(config.lstm_hidden)
        self.rod = RodLengthMLP(config.rod_hidden)
        self.interaction = InteractionMLP(config.interaction_hidden)
        self.log_mu = nn.Parameter(torch.tensor(math.log(K.FRICTION)))

    def mu(self):
        return torch.exp(self.log_mu)


class TorchLearnedForces:
    """``LearnedForces`` for ``rollout`` backed by ``IPMNets`` (training, with gradients)."""

    def __init__(self, nets: IPMNets):
        self.nets = nets

    def initial_hidden(self, like, batch):
        rows = math.prod(batch)
        z = like.new_zeros((rows, self.nets.self_force.hidden))
        return (z, z)

    def self_force(self, features, hidden):
        """features (..., k) → (the LSTM's outputs (..., m), hidden): k, m = 7, 4 for the
        dataset LSTM, 9, 6 for the artist stage's."""
        shape = features.shape[:-1]
        f, h, c = self.nets.self_force(features.reshape(-1, features.shape[-1]), *hidden)
        return f.reshape(*shape, f.shape[-1]), (h, c)

    def rod_delta(self, features):
        return self.nets.rod(features.reshape(-1, 13)).reshape(features.shape[:-1])

    def interaction(self, features):
        out = self.nets.interaction(features.reshape(-1, 10))
        return out.reshape(*features.shape[:-1], 4)

    def friction_coefficient(self):
        return self.nets.mu()


#: Input scales of the balance-frame features (``physics.self_frame``): rod vector m,
#: cart velocity m/s, relative hip velocity m/s, mass kg.
BALANCE_SCALE = (0.2, 0.2, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 100.0)
PUSH_SCALE = 300.0  # N: the push's size (``PhysicsConfig.push_input``)
#: Output scales: cart force N (2), hip force N (3); the rod change is tanh-bounded.
BALANCE_OUT_SCALE = (100.0, 100.0, 100.0, 100.0, 100.0)
PRESET_LABELS = ("weak", "medium", "strong")


class BalanceLSTM(nn.Module):
    """The artist self-force, one step in the balance frame (``physics.self_frame``):
    features (B, k), h, c (B, H) → outputs (B, 6) ``[F_cart (2) N, F_hip (3) N, Δl m]``,
    h, c; k = 9, or 10 with the push's size (``PhysicsConfig.push_input``). Starts as physics
    only (zero output)."""

    def __init__(self, hidden: int = 128, features: int = 9):
        super().__init__()
        if features not in (NUM_FEATURES, NUM_FEATURES + 1):
            raise ValueError(f"the balance LSTM takes {NUM_FEATURES} or {NUM_FEATURES + 1} "
                             f"features, not {features}")  # fmt: skip
        self.hidden = hidden
        self.features = features
        self.cell = nn.LSTMCell(features, hidden)
        self.head = mlp([hidden, hidden, 6])
        _zero_last(self.head)
        scale = BALANCE_SCALE + ((PUSH_SCALE,) if features > NUM_FEATURES else ())
        self.register_buffer("in_scale", torch.tensor(scale))
        self.register_buffer("out_scale", torch.tensor(BALANCE_OUT_SCALE))

    def forward(self, features, h, c):
        h, c = self.cell(features / self.in_scale, (h, c))
        raw = self.head(h)
        force = raw[:, :5] * self.out_scale
        delta = K.ROD_STEP_MAX * torch.tanh(raw[:, 5:6])
        return torch.cat([force, delta], dim=-1), h, c


class ArtistNets(nn.Module):
    """The learned parts of artist scenes: the balance-frame LSTM, friction μ, and the
    force level (N) of each push preset, learned with them (``train_artist``)."""

    def __init__(self, hidden: int = 128, preset_init=(150.0, 200.0, 250.0),
                 friction_init: float = K.FRICTION, features: int = 9):  # fmt: skip
        super().__init__()
        self.self_force = BalanceLSTM(hidden, features)
        self.log_mu = nn.Parameter(torch.tensor(math.log(friction_init)))
        self.log_preset = nn.Parameter(torch.log(torch.tensor(preset_init)))

    def mu(self):
        return torch.exp(self.log_mu)

    def presets(self) -> dict[str, float]:
        """Preset label → force level (N)."""
        values = torch.exp(self.log_preset).detach().tolist()
        return dict(zip(PRESET_LABELS, values, strict=True))


class TorchArtistForces(TorchLearnedForces):
    """``LearnedForces`` of ``ArtistNets`` (physics with ``balance_frame=True``): the
    self-force alone (it gives the rod change too; artist scenes have no learned
    interaction)."""

    def rod_delta(self, features):
        raise NotImplementedError("the artist network gives the rod change with the force")

    def interaction(self, features):
        raise NotImplementedError("artist scenes use no learned interaction")
