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
