"""LDP prediction from exported models: IPM rollout + body restoration (numpy + onnxruntime).

``models/ldp.json`` (the manifest written by training) lists the physics settings of
each scenario and the friction μ; the networks are validated ONNX files beside it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..bvh import Motion
from ..errors import ModelError
from ..physics.inputs import batch_trials
from ..physics.rollout import PhysicsConfig, rollout
from .ipm_forces import INTERACTION, ROD_LENGTH, SELF_FORCE, OnnxLearnedForces
from .model_files import OnnxModel
from .restoration import Restorer

MANIFEST = "ldp.json"
MANIFEST_VERSION = 1


def read_manifest(model_dir: Path) -> dict:
    """Read and check ``ldp.json``; raises ModelError naming what is wrong."""
    path = Path(model_dir) / MANIFEST
    if not path.is_file():
        raise ModelError(
            f"no LDP model in {model_dir}: {MANIFEST} is missing (train or copy models/)"
        )
    try:
        manifest = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ModelError(f"{path} is not valid JSON: {exc}") from None
    if manifest.get("format_version") != MANIFEST_VERSION:
        raise ModelError(
            f"{path}: format_version {manifest.get('format_version')!r}, "
            f"expected {MANIFEST_VERSION}"
        )
    for key in ("friction_mu", "physics"):
        if key not in manifest:
            raise ModelError(f"{path}: missing field {key!r}")
    return manifest


class LDPPredictor:
    """Predicts every person's motion of a trial or scene (see ``predict``)."""

    def __init__(self, model_dir: Path):
        model_dir = Path(model_dir)
        self.manifest = read_manifest(model_dir)
        load = lambda name: OnnxModel.load(model_dir / f"{name}.onnx")  # noqa: E731
        self.forces = OnnxLearnedForces(
            load(SELF_FORCE), load(ROD_LENGTH), load(INTERACTION), self.manifest["friction_mu"]
        )
        self.restorer = Restorer.load(model_dir)

    def physics(self, scenario: str) -> PhysicsConfig:
        settings = self.manifest["physics"].get(scenario)
        if settings is None:
            raise ModelError(f"model has no physics settings for scenario {scenario!r}")
        return PhysicsConfig(**settings)

    def rollout_trial(self, trial):
        """IPM states of a recorded trial: q (N, T, 4), rod (N, T), cart height (N,)."""
        batch = batch_trials([trial])
        out = rollout(batch.inputs, trial.num_frames - 1, self.forces, self.physics(trial.scenario))
        n = trial.num_people
        return out.q[0, :n], out.rod[0, :n], batch.cart_height[0, :n]

    def predict(self, trial) -> list[Motion]:
        """One predicted Motion per person (frame 0 = the trial's frame 0)."""
        q, rod, height = self.rollout_trial(trial)
        first = [_first_frame(m) for m in trial.motions]
        return self.restorer.restore(first, np.asarray(q), np.asarray(rod), np.asarray(height))


def _first_frame(motion: Motion) -> Motion:
    return Motion(
        offsets=motion.offsets,
        root_positions=motion.root_positions[:1],
        rotations=motion.rotations[:1],
        frame_time=motion.frame_time,
    )


def load_predictor(model_dir) -> LDPPredictor:
    """Load and validate the exported LDP model in ``model_dir``."""
    return LDPPredictor(Path(model_dir))
