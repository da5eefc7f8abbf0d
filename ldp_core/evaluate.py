"""Evaluation of motion predictors on FZJ Push trials (spec §7).

A predictor gets a whole ``Trial`` and returns one predicted ``Motion`` per person: the
person's own bone offsets (m), ``T`` frames of root positions ``(T, 3)`` m and local
rotations ``(T, 22, 3, 3)``, frame 0 equal to the recorded frame 0. Honest predictors use only
frame 0, the masses and the push rows of the trial. Metrics are computed on world joint
positions (FK, m, +z up, 60 Hz) over frames 1 … T−1 (see ``ldp_core.metrics``), pooled over
the split and broken down by push label where the trial has one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from .bvh import Motion, write_bvh
from .data import Trial
from .errors import DataError, ModelError
from .kinematics import forward_kinematics
from .metrics import MetricAccumulator

LABELS = ("weak", "medium", "strong")
#: A prediction's frame 0 may differ from the recording by this much (m) — rounding only.
FRAME0_TOLERANCE_M = 1e-3
OFFSET_TOLERANCE_M = 1e-6

ProgressCallback = Callable[[int, int, str], None]


@runtime_checkable
class TrialPredictor(Protocol):
    """Anything with ``predict(trial) -> list[Motion]`` (one per person, ``trial.num_frames``
    frames each, frame 0 = the recorded frame 0)."""

    def predict(self, trial: Trial) -> list[Motion]: ...


class FrozenPredictor:
    """Baseline: every person keeps its frame-0 pose for the whole trial (X_t = X_0)."""

    name = "frozen"

    def predict(self, trial: Trial) -> list[Motion]:
        frames = trial.num_frames
        return [
            Motion(
                offsets=m.offsets,
                root_positions=np.repeat(m.root_positions[:1], frames, axis=0),
                rotations=np.repeat(m.rotations[:1], frames, axis=0),
                frame_time=m.frame_time,
            )
            for m in trial.motions
        ]


class ReplayPredictor:
    """Replays predictions made once (``{trial name: motions}``), each passed through
    ``transform`` if given (e.g. a foot-contact cleanup): scores several post-processes of
    one model run without running the model again."""

    name = "replay"

    def __init__(
        self,
        predictions: dict[str, list[Motion]],
        transform: Callable[[list[Motion]], list[Motion]] | None = None,
    ) -> None:
        self.predictions, self.transform = predictions, transform

    def predict(self, trial: Trial) -> list[Motion]:
        motions = self.predictions[trial.name]
        return motions if self.transform is None else self.transform(motions)


def prediction_positions(trial: Trial, motions: list[Motion]) -> np.ndarray:
    """Check a predictor's output for ``trial`` and return its positions ``(N, T, 22, 3)`` m.

    Raises ``ModelError`` for the wrong number of people or frames, a changed skeleton, or a
    frame 0 that is not the recorded one.
    """
    if not isinstance(motions, list | tuple) or len(motions) != trial.num_people:
        count = len(motions) if isinstance(motions, list | tuple) else type(motions).__name__
        raise ModelError(
            f"{trial.name}: expected {trial.num_people} predicted motions, got {count}"
        )
    out = np.empty((trial.num_people, trial.num_frames, *trial.positions.shape[2:]))
    for n, (pred, true) in enumerate(zip(motions, trial.motions, strict=True)):
        if not isinstance(pred, Motion):
            raise ModelError(
                f"{trial.name} person {n}: expected a Motion, got {type(pred).__name__}"
            )
        if pred.num_frames != trial.num_frames:
            raise ModelError(
                f"{trial.name} person {n}: expected {trial.num_frames} frames "
                f"(frame 0 included), got {pred.num_frames}"
            )
        if np.abs(pred.offsets - true.offsets).max() > OFFSET_TOLERANCE_M:
            raise ModelError(
                f"{trial.name} person {n}: prediction changed the person's bone offsets"
            )
        out[n] = forward_kinematics(true.offsets, pred.root_positions, pred.rotations)
        drift = np.linalg.norm(out[n, 0] - trial.positions[n, 0], axis=-1).max()
        if drift > FRAME0_TOLERANCE_M:
            raise ModelError(
                f"{trial.name} person {n}: predicted frame 0 is {drift * 1000:.1f} mm from the "
                "given frame 0 (it must be the input frame)"
            )
    return out


def save_predictions(save_dir: str | Path, predictions: Iterable[tuple[Trial, list[Motion]]]):
    """Write one BVH per recorded file, at the same path relative to ``save_dir``."""
    root = Path(save_dir)
    for trial, motions in predictions:
        for relative, motion in zip(trial.files, motions, strict=True):
            write_bvh(root / relative, motion)


def evaluate(
    trials: list[Trial],
    predictor: TrialPredictor,
    save_dir: str | Path | None = None,
    progress: ProgressCallback | None = None,
) -> dict:
    """Run ``predictor`` on every trial and pool the §7 metrics.

    Returns ``{"scenario", "splits", "num_trials", "metrics", "by_label"}``; ``metrics`` and
    each ``by_label[label]`` are ``MetricAccumulator.result()`` dicts (m; FSE in cm; counts),
    with the ground truth's own FSE as ``fse_ground_truth``. ``progress(done, total, name)``
    is called after each trial. Predictions are written to ``save_dir`` only after every
    trial succeeded.
    """
    if not trials:
        raise DataError("no trials to evaluate")
    overall = MetricAccumulator()
    by_label: dict[str, MetricAccumulator] = {}
    kept: list[tuple[Trial, list[Motion]]] = []
    for done, trial in enumerate(trials, start=1):
        motions = predictor.predict(trial)
        positions = prediction_positions(trial, motions)
        overall.add(positions, trial.positions)
        if trial.push_label is not None:
            by_label.setdefault(trial.push_label, MetricAccumulator()).add(
                positions, trial.positions
            )
        if save_dir is not None:
            kept.append((trial, list(motions)))
        if progress is not None:
            progress(done, len(trials), trial.name)
    if save_dir is not None:
        save_predictions(save_dir, kept)
    order = [lab for lab in LABELS if lab in by_label] + sorted(set(by_label) - set(LABELS))
    return {
        "scenario": "+".join(sorted({t.scenario for t in trials})),
        "splits": sorted({t.split for t in trials}),
        "num_trials": len(trials),
        "metrics": overall.result(),
        "by_label": {label: by_label[label].result() for label in order},
    }
