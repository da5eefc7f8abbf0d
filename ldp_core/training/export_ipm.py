"""Export the learned IPM forces to ONNX (names match ``ldp_core.runtime.ipm_forces``)."""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from ..runtime.ipm_forces import INTERACTION, ROD_LENGTH, SELF_FORCE, ipm_file
from .export import export_onnx
from .ipm_model import IPMNets


class _Single(nn.Module):
    def __init__(self, module: nn.Module):
        super().__init__()
        self.module = module

    def forward(self, features):
        return self.module(features)


def export_ipm(nets: IPMNets, out_dir: Path, meta: dict, prefix: str = "ipm") -> list[Path]:
    """Write the three IPM networks as ``<prefix>_*.onnx`` + sidecars; returns the paths."""
    nets = nets.float().eval()
    hidden = nets.config.lstm_hidden
    b = 3
    paths = [
        export_onnx(
            nets.self_force,
            {
                "features": torch.zeros(b, 7),
                "h": torch.zeros(b, hidden),
                "c": torch.zeros(b, hidden),
            },
            ["force", "h_next", "c_next"],
            out_dir / f"{ipm_file(prefix, SELF_FORCE)}.onnx",
            {**meta, "lstm_hidden": hidden, "description": "LSTM self-force, one step (SI in/out)"},
        ),
        export_onnx(
            _Single(nets.rod),
            {"features": torch.zeros(b, 13)},
            ["delta"],
            out_dir / f"{ipm_file(prefix, ROD_LENGTH)}.onnx",
            {**meta, "description": "rod-length change per frame (m)"},
        ),
        export_onnx(
            _Single(nets.interaction),
            {"features": torch.zeros(b, 10)},
            ["force"],
            out_dir / f"{ipm_file(prefix, INTERACTION)}.onnx",
            {**meta, "description": "interaction correction force on person n from j"},
        ),
    ]
    return paths
