"""The learned IPM forces at inference: ONNX graphs run by onnxruntime (no torch).

Implements ``ldp_core.physics.rollout.LearnedForces`` so that inference runs the very
same ``rollout`` as training. Networks take float32; the physics stays float64.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .model_files import OnnxModel

SELF_FORCE = "self_force"
ROD_LENGTH = "rod_length"
INTERACTION = "interaction"


def ipm_file(prefix: str, part: str) -> str:
    """File stem of one IPM network, e.g. ``ipm_group_self_force``."""
    return f"{prefix}_{part}"


class OnnxLearnedForces:
    """LSTM self-force, rod-length MLP, interaction MLP and friction μ from ONNX files.

    The artist set (``physics.self_frame``) has the self-force alone: its LSTM takes the
    9 balance-frame features and gives 6 outputs; ``rod`` and ``interaction`` are None."""

    def __init__(self, self_force: OnnxModel, rod: OnnxModel | None,
                 interaction: OnnxModel | None, mu: float):  # fmt: skip
        self.self_force_model = self_force
        self.rod_model = rod
        self.interaction_model = interaction
        self.mu = float(mu)
        self.hidden = int(self_force.meta["lstm_hidden"])

    @classmethod
    def load(cls, model_dir, prefix: str, mu: float, parts=(SELF_FORCE, ROD_LENGTH, INTERACTION)):
        """Load and validate the networks ``<prefix>_<part>.onnx`` of ``model_dir`` (the
        self-force always; the others where ``parts`` names them)."""
        load = lambda part: OnnxModel.load(Path(model_dir) / f"{ipm_file(prefix, part)}.onnx")  # noqa: E731
        rod = load(ROD_LENGTH) if ROD_LENGTH in parts else None
        interaction = load(INTERACTION) if INTERACTION in parts else None
        return cls(load(SELF_FORCE), rod, interaction, mu)

    def initial_hidden(self, like, batch):
        z = np.zeros((math.prod(batch), self.hidden), dtype=np.float32)
        return (z, z)

    def self_force(self, features, hidden):
        shape = features.shape[:-1]
        out = self.self_force_model.run(
            {"features": features.reshape(-1, features.shape[-1]), "h": hidden[0], "c": hidden[1]}
        )
        force = out["force"].astype(np.float64).reshape(*shape, -1)
        return force, (out["h_next"], out["c_next"])

    def rod_delta(self, features):
        out = self.rod_model.run({"features": features.reshape(-1, 13)})
        return out["delta"].astype(np.float64).reshape(features.shape[:-1])

    def interaction(self, features):
        out = self.interaction_model.run({"features": features.reshape(-1, 10)})
        return out["force"].astype(np.float64).reshape(*features.shape[:-1], 4)

    def friction_coefficient(self):
        return self.mu


class EnsembleForces:
    """The mean of several ``OnnxLearnedForces`` (IPM seeds) inside the step: every force,
    rod-length change and friction μ is the members' mean, each member keeping its own LSTM
    state. The state is the members' ``(h, c)`` side by side along the feature axis —
    ``(rows, K·H)`` each, the single set's layout with K times the width — so that code that
    splits it by people (the Ray engine's tiles) works unchanged."""

    def __init__(self, members):
        members = list(members)
        if not members:
            raise ValueError("EnsembleForces needs at least one member")
        self.members = members
        self.widths = [int(m.hidden) for m in members]
        self.hidden = sum(self.widths)

    def _split(self, x):
        return np.split(x, np.cumsum(self.widths)[:-1], axis=-1)

    def initial_hidden(self, like, batch):
        z = np.zeros((math.prod(batch), self.hidden), dtype=np.float32)
        return (z, z)

    def self_force(self, features, hidden):
        forces, hs, cs = [], [], []
        for member, h, c in zip(self.members, self._split(hidden[0]), self._split(hidden[1]),
                                strict=True):  # fmt: skip
            force, (h_next, c_next) = member.self_force(features, (h, c))
            forces.append(force)
            hs.append(h_next)
            cs.append(c_next)
        return np.mean(forces, axis=0), (np.concatenate(hs, -1), np.concatenate(cs, -1))

    def rod_delta(self, features):
        return np.mean([m.rod_delta(features) for m in self.members], axis=0)

    def interaction(self, features):
        return np.mean([m.interaction(features) for m in self.members], axis=0)

    def friction_coefficient(self):
        return float(np.mean([m.friction_coefficient() for m in self.members]))
