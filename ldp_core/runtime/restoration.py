"""Skeleton restoration at inference (spec §6): full-body motion from IPM states.

numpy + onnxruntime only (no torch). ``Restorer.load(model_dir)`` reads the four exported
networks (lower/upper decoder and latent sampler, see ``MODEL_FILES``), checks that they
belong together, and ``Restorer.restore`` rebuilds every person's motion frame by frame:
frame 0 is the given first frame exactly; each later frame puts the hip at the IPM hip
point ``c + l·d(θ, φ)`` and takes its local joint rotations from the networks (lower body
first, then upper body), deterministic (the samplers' latent codes, no random draws).
Joint positions are forward kinematics of the person's own bone offsets, so bone lengths
are exact. Units: metres, radians; +z up; 60 Hz.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..bvh import Motion
from ..errors import ModelError, SceneError
from . import restoration_features as rf
from .model_files import OnnxModel

MODEL_FILES = {
    "lower_decoder": "restore_lower_decoder.onnx",
    "lower_sampler": "restore_lower_sampler.onnx",
    "upper_decoder": "restore_upper_decoder.onnx",
    "upper_sampler": "restore_upper_sampler.onnx",
}
_WIDTHS = {
    "lower_frame": rf.LOWER_FRAME_DIM,
    "upper_frame": rf.UPPER_FRAME_DIM,
    "lower_next": rf.LOWER_FRAME_DIM,
    "ipm": rf.IPM_DIM,
}


def _check_set(models: dict[str, OnnxModel]) -> None:
    """The four files must be the roles they claim, of this feature layout, from one run."""
    run_ids = {}
    for role, model in models.items():
        meta = model.meta
        if meta.get("role") != role:
            raise ModelError(
                f"{model.path}: expected a restoration {role}, "
                f"sidecar says role {meta.get('role')!r}"
            )
        if meta.get("feature_version") != rf.FEATURE_VERSION:
            raise ModelError(
                f"{model.path}: expected restoration feature_version {rf.FEATURE_VERSION}, "
                f"found {meta.get('feature_version')!r} (model from another code version)"
            )
        for spec in model.sidecar["inputs"]:
            want = _WIDTHS.get(spec["name"])
            if want is not None and spec["shape"][1:] != [want]:
                raise ModelError(
                    f"{model.path}: input '{spec['name']}' should be "
                    f"['batch', {want}], sidecar says {spec['shape']}"
                )
        run_ids[role] = meta.get("run_id")
    if len(set(run_ids.values())) != 1:
        raise ModelError(f"restoration networks come from different training runs: {run_ids}")


class Restorer:
    """The restoration networks of one training run; see the module docstring."""

    def __init__(self, models: dict[str, OnnxModel]) -> None:
        _check_set(models)
        self.models = models
        self.networks = rf.Networks(
            lambda low, ipm: self._run("lower_sampler", "z", lower_frame=low, ipm=ipm),
            lambda z, low: self._run("lower_decoder", "delta", z=z, lower_frame=low),
            lambda up, low_next, ipm: self._run(
                "upper_sampler", "z", upper_frame=up, lower_next=low_next, ipm=ipm
            ),
            lambda z, up, low_next: self._run(
                "upper_decoder", "delta", z=z, upper_frame=up, lower_next=low_next
            ),
        )

    @classmethod
    def load(cls, model_dir: str | os.PathLike) -> Restorer:
        """Load and validate the four networks in ``model_dir`` (``ModelError`` if not)."""
        model_dir = Path(model_dir)
        return cls({role: OnnxModel.load(model_dir / f) for role, f in MODEL_FILES.items()})

    @property
    def meta(self) -> dict:
        """Sidecar meta of the lower decoder (training config, validation numbers, ...)."""
        return self.models["lower_decoder"].meta

    def _run(self, role: str, output: str, **inputs: np.ndarray) -> np.ndarray:
        return self.models[role].run(inputs)[output].astype(np.float64)

    def restore(
        self,
        first_frames: Sequence[Motion],
        q: np.ndarray,
        rod: np.ndarray,
        cart_height: np.ndarray,
        on_frame: Callable[[int], object] | None = None,
    ) -> list[Motion]:
        """Full-body motions of N people from their first frames and IPM trajectories.

        first_frames: N motions, frame 0 of each is used (pose, bone offsets, frame time);
        q: (N, T, 4) ``[x, y, θ, φ]`` (m, rad); rod: (N, T) rod lengths (m); cart_height:
        (N,) cart heights (m); on_frame: called with t after frame t is restored (progress;
        an exception it raises stops the restoration). Returns N motions of T frames
        (frame 0 = the given frame).
        Raises ``SceneError`` for inconsistent shapes or non-finite values.
        """
        n = len(first_frames)
        q = np.asarray(q, dtype=np.float64)
        rod = np.asarray(rod, dtype=np.float64)
        height = np.asarray(cart_height, dtype=np.float64).reshape(-1)
        if q.ndim != 3 or q.shape[0] != n or q.shape[2] != 4 or q.shape[1] < 1:
            raise SceneError(f"restore: q must be (N={n}, T, 4) IPM states, got {q.shape}")
        if rod.shape != q.shape[:2] or height.shape != (n,):
            raise SceneError(
                f"restore: rod must be {q.shape[:2]} and cart_height ({n},), "
                f"got {rod.shape} and {height.shape}"
            )
        for name, arr in (("q", q), ("rod", rod), ("cart_height", height)):
            if not np.all(np.isfinite(arr)):
                raise SceneError(f"restore: {name} contains NaN or inf")
        if n == 0:
            return []
        offsets = np.stack([m.offsets for m in first_frames])
        rotations = np.stack([m.rotations[0] for m in first_frames])
        roots = np.stack([m.root_positions[0] for m in first_frames])
        state = rf.initial_state(offsets, roots, rotations, height)
        frames = q.shape[1]
        # Filled frame by frame (no list of frames to stack: half the peak memory).
        rot_seq = np.empty((n, frames, *rotations.shape[1:]))  # (N, T, 22, 3, 3)
        root_seq = np.empty((n, frames, 3))
        rot_seq[:, 0], root_seq[:, 0] = rotations, roots
        for t in range(frames - 1):
            new = rf.restoration_step(
                state, q[:, t], rod[:, t], q[:, t + 1], rod[:, t + 1], self.networks
            )
            state = new
            rot_seq[:, t + 1] = state.rotations
            root_seq[:, t + 1] = state.positions[:, 0] - offsets[:, 0]
            if on_frame is not None:
                on_frame(t + 1)
        return [
            Motion(m.offsets, root_seq[i], rot_seq[i], frame_time=m.frame_time)
            for i, m in enumerate(first_frames)
        ]
