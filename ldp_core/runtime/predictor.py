"""LDP prediction from exported models: IPM rollout + body restoration (numpy + onnxruntime).

``models/ldp.json`` (the manifest written by training, ``model_set``) lists every file of
the set with its SHA-256 and, per scenario, the IPM network set (file prefix), its
friction μ and the physics settings; the networks are validated ONNX files beside it.
Single people use the single-person set; groups use the set fine-tuned on groups (chosen
on validation: fine-tuning on groups improves groups but worsens single people).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..bvh import Motion
from ..errors import ModelError
from ..physics.inputs import batch_trials
from ..physics.rollout import PhysicsConfig, rollout
from .foot_contact import clean_foot_contacts
from .ipm_forces import OnnxLearnedForces
from .model_set import MANIFEST, MANIFEST_VERSION, read_model_set  # noqa: F401 (re-exported)
from .restoration import Restorer

SCENARIOS = ("single", "group")


def read_manifest(model_dir: Path) -> dict:
    """Read ``ldp.json`` and verify that the whole model set belongs together
    (``model_set.read_model_set``); raises ModelError naming the file that does not."""
    return read_model_set(model_dir)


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
