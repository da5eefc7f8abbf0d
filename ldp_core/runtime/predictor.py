"""LDP prediction from exported models: IPM rollout + body restoration (numpy + onnxruntime).

``models/ldp.json`` (the manifest written by training) lists, per scenario, the IPM
network set (file prefix), its friction μ and the physics settings; the networks are
validated ONNX files beside it. Single people use the single-person set; groups use
the set fine-tuned on groups (chosen on validation: fine-tuning on groups improves
groups but worsens single people).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..bvh import Motion
from ..errors import ModelError
from ..physics.inputs import batch_trials
from ..physics.rollout import PhysicsConfig, rollout
from .foot_contact import clean_foot_contacts
from .ipm_forces import OnnxLearnedForces
from .restoration import Restorer

MANIFEST = "ldp.json"
MANIFEST_VERSION = 2
SCENARIOS = ("single", "group")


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
    for scenario in SCENARIOS:
        entry = manifest.get("ipm", {}).get(scenario)
        if not isinstance(entry, dict) or not {"prefix", "friction_mu", "physics"} <= set(entry):
            raise ModelError(f"{path}: missing IPM settings (prefix, friction_mu, physics) "
                             f"for scenario {scenario!r}")  # fmt: skip
    return manifest


class LDPPredictor:
    """Predicts every person's motion of a trial or scene (see ``predict``).

    ``foot_contact``: plant the feet during ground contacts after restoration
    (``foot_contact.clean_foot_contacts``); independent of the manifest. On by default:
    on validation it brings foot skating below the ground truth's (single 0.197 → 0.007
    cm, group 0.157 → 0.002 cm) for a small MPJPE cost (+0.04 cm single, +0.4 cm group;
    docs/restoration.md, "Foot contact cleanup") — skating feet are what animators see.
    """

    def __init__(self, model_dir: Path, foot_contact: bool = True):
        model_dir = Path(model_dir)
        self.foot_contact = bool(foot_contact)
        self.manifest = read_manifest(model_dir)
        ipm = self.manifest["ipm"]
        self.forces = {
            s: OnnxLearnedForces.load(model_dir, ipm[s]["prefix"], ipm[s]["friction_mu"])
            for s in SCENARIOS
        }
        self.restorer = Restorer.load(model_dir)

    def physics(self, scenario: str) -> PhysicsConfig:
        """Physics settings of ``scenario`` ('single' or 'group')."""
        if scenario not in SCENARIOS:
            raise ModelError(f"unknown scenario {scenario!r}, expected one of {SCENARIOS}")
        try:
            return PhysicsConfig(**self.manifest["ipm"][scenario]["physics"])
        except TypeError as exc:
            raise ModelError(
                f"invalid physics settings for {scenario!r} in {MANIFEST}: {exc}"
            ) from None

    def rollout_trial(self, trial):
        """IPM states of a recorded trial: q (N, T, 4), rod (N, T), cart height (N,)."""
        batch = batch_trials([trial])
        forces = self.forces[trial.scenario]
        out = rollout(batch.inputs, trial.num_frames - 1, forces, self.physics(trial.scenario))
        n = trial.num_people
        return out.q[0, :n], out.rod[0, :n], batch.cart_height[0, :n]

    def predict(self, trial) -> list[Motion]:
        """One predicted Motion per person (frame 0 = the trial's frame 0)."""
        q, rod, height = self.rollout_trial(trial)
        first = [_first_frame(m) for m in trial.motions]
        motions = self.restorer.restore(first, np.asarray(q), np.asarray(rod), np.asarray(height))
        return clean_foot_contacts(motions) if self.foot_contact else motions


def _first_frame(motion: Motion) -> Motion:
    return Motion(
        offsets=motion.offsets,
        root_positions=motion.root_positions[:1],
        rotations=motion.rotations[:1],
        frame_time=motion.frame_time,
    )


def load_predictor(model_dir, foot_contact: bool = True) -> LDPPredictor:
    """Load and validate the exported LDP model in ``model_dir`` (``foot_contact``: see
    ``LDPPredictor``)."""
    return LDPPredictor(Path(model_dir), foot_contact=foot_contact)
