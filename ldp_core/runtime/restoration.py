"""Skeleton restoration at inference (spec §6): full-body motion from IPM states.

numpy + onnxruntime only (no torch). ``Restorer.load(model_dir)`` reads the four exported
networks (lower/upper decoder and latent sampler, see ``MODEL_FILES``), checks that they
belong together, and ``Restorer.restore`` rebuilds every person's motion frame by frame:
frame 0 is the given first frame exactly; each later frame puts the hip at the IPM hip
point ``c + l·d(θ, φ)`` and takes its local joint rotations from the networks (lower body
first, then upper body), deterministic: the samplers' latent codes, plus, only where the
caller asks for a variation, given offsets (``latent_offsets``, see ``latent_variation``).
Joint positions are forward kinematics of the person's own bone offsets, so bone lengths
are exact. Units: metres, radians; +z up; 60 Hz.
"""

from __future__ import annotations

import os
import zlib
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

    @property
    def latent_sizes(self) -> tuple[int, int]:
        """Widths of the lower and upper latent codes (the decoders' ``z`` input)."""
        sizes = []
        for role in ("lower_decoder", "upper_decoder"):
            spec = [s for s in self.models[role].sidecar["inputs"] if s["name"] == "z"]
            sizes.append(int(spec[0]["shape"][1]))
        return sizes[0], sizes[1]

    def _shifted(self, low_off: np.ndarray, up_off: np.ndarray) -> rf.Networks:
        """The networks with ``low_off`` (N, Zl) and ``up_off`` (N, Zu) added to the
        samplers' latent codes (one step of a sampled variation)."""
        base = self.networks
        return base._replace(
            lower_latent=lambda low, ipm: base.lower_latent(low, ipm) + low_off,
            upper_latent=lambda up, low_next, ipm: base.upper_latent(up, low_next, ipm) + up_off,
        )

    def restore(
        self,
        first_frames: Sequence[Motion],
        q: np.ndarray,
        rod: np.ndarray,
        cart_height: np.ndarray,
        on_frame: Callable[[int], object] | None = None,
        latent_offsets: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> list[Motion]:
        """Full-body motions of N people from their first frames and IPM trajectories.

        first_frames: N motions, frame 0 of each is used (pose, bone offsets, frame time);
        q: (N, T, 4) ``[x, y, θ, φ]`` (m, rad); rod: (N, T) rod lengths (m); cart_height:
        (N,) cart heights (m); on_frame: called with t after frame t is restored (progress;
        an exception it raises stops the restoration); latent_offsets: None (the samplers'
        codes) or ``(lower (N, T − 1, Zl), upper (N, T − 1, Zu))`` added to the codes of step
        t → t+1 (a sampled variation, ``latent_variation``). Returns N motions of T frames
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
        if latent_offsets is not None:
            widths = self.latent_sizes
            for part, arr, width in zip(("lower", "upper"), latent_offsets, widths, strict=True):
                if arr.shape != (n, q.shape[1] - 1, width) or not np.all(np.isfinite(arr)):
                    raise SceneError(
                        f"restore: {part} latent offsets must be finite "
                        f"{(n, q.shape[1] - 1, width)}, got {arr.shape}"
                    )
        if n == 0:
            return []
        offsets = np.stack([m.offsets for m in first_frames])
        rotations = np.stack([m.rotations[0] for m in first_frames])
        roots = np.stack([m.root_positions[0] for m in first_frames])
        state = rf.initial_state(offsets, roots, rotations, height)
        hd = rf.heading(state.rotations[:, 0])
        low = rf.lower_frame(state, hd)
        path = rf.pendulum_frames(q, rod, height[:, None])  # every frame's points at once
        frames = q.shape[1]
        # Filled frame by frame (no list of frames to stack: half the peak memory).
        rot_seq = np.empty((n, frames, *rotations.shape[1:]))  # (N, T, 22, 3, 3)
        root_seq = np.empty((n, frames, 3))
        rot_seq[:, 0], root_seq[:, 0] = rotations, roots
        for t in range(frames - 1):
            networks = self.networks
            if latent_offsets is not None:
                networks = self._shifted(latent_offsets[0][:, t], latent_offsets[1][:, t])
            now, nxt = (rf.PendulumFrame(*(x[:, k] for x in path)) for k in (t, t + 1))
            state, hd, low = rf.step_features(state, hd, low, now, nxt, networks)
            rot_seq[:, t + 1] = state.rotations
            root_seq[:, t + 1] = state.positions[:, 0] - offsets[:, 0]
            if on_frame is not None:
                on_frame(t + 1)
        return [
            Motion(m.offsets, root_seq[i], rot_seq[i], frame_time=m.frame_time)
            for i, m in enumerate(first_frames)
        ]


#: Correlation time of a sampled variation's latent offsets (s): the codes wander smoothly,
#: about as fast as a step, so the body varies without jitter.
VARIATION_TIME_S = 0.5


def latent_variation(
    variations: Sequence[tuple[int, str]],
    steps: int,
    sizes: tuple[int, int],
    scale: float,
    fps: int = 60,
) -> tuple[np.ndarray, np.ndarray]:
    """Latent offsets of N people's sampled variations: ``(lower (N, steps, Zl), upper (N,
    steps, Zu))``. Per code dimension a stationary, smooth Gaussian process: white noise
    through two first-order low-pass stages of time constant ``VARIATION_TIME_S`` (started
    ``12·VARIATION_TIME_S`` early, so frame 0 is already stationary), standard deviation
    ``scale`` in the prior's N(0, I) units. Person k's draws come from ``variations[k] =
    (seed, key)`` (the scene's seed and their name) alone: the same seed gives the same
    variation whatever else is in the scene or how people are batched."""
    width, burn = sum(sizes), int(round(12 * VARIATION_TIME_S * fps))
    noise = np.empty((len(variations), burn + max(steps, 1), width))
    for k, (seed, key) in enumerate(variations):
        tag = zlib.crc32(key.encode("utf-8", "surrogatepass"))
        noise[k] = np.random.default_rng([int(seed), tag]).standard_normal(noise.shape[1:])
    keep = float(np.exp(-1.0 / (VARIATION_TIME_S * fps)))
    kick = 1.0 - keep
    for _ in range(2):  # in place: x[t] = keep·x[t−1] + (1 − keep)·x[t]
        for t in range(1, noise.shape[1]):
            noise[:, t] = keep * noise[:, t - 1] + kick * noise[:, t]
    # Stage 1 leaves the variance (1 − a)/(1 + a); stage 2 multiplies it by
    # (1 − a)²·Σ_ij a^(i+j+|i−j|) = (1 − a)²·(1 + a²)/(1 − a²)².
    gain = kick / (1.0 + keep) * kick * kick * (1.0 + keep * keep) / (1.0 - keep * keep) ** 2
    noise = (scale / np.sqrt(gain)) * noise[:, burn : burn + steps]
    return noise[..., : sizes[0]], noise[..., sizes[0] :]
