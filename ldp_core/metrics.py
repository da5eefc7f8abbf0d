"""Evaluation metrics of spec §7 (numpy only).

Inputs are world joint positions in metres, ``(N, T, 22, 3)`` per trial (N people, T frames
at 60 Hz, frame 0 the given one, +z up). Every metric is taken over the predicted frames
1 … T−1 of all people and pooled over all person-frames of the split (sums and counts are
accumulated; no per-trial means):

* ``mpjpe``  mean L2 joint error over frames × people × 22 joints (m);
* ``hip_ade`` mean L2 error of joint 0 (m);
* ``hip_fde`` L2 error of joint 0 at frame T−1, averaged over all person-sequences (each
  person of each trial counts once; m);
* ``mble``   mean |predicted − true bone length| over the 21 bones (m);
* ``fse``    foot-skating of the *prediction* (cm): for toes 17 and 21 at every frame t ≥ 1,
  ``v · (2 − 2^{h/H})`` with ``v`` the horizontal toe displacement from frame t−1 to t in
  **cm per frame**, ``h`` the toe height above z = 0 at frame t in **cm**, H = 2.5 cm, and
  weight 0 when h ≥ H; averaged over all toe-frames (2 per person-frame).
* ``fse_ground_truth`` the same for the recorded motion, to report beside the model.

Decision record: this reading (displacement since the previous frame, heights and
displacements both in cm, floor at z = 0 as in the data, frame 0 only as the reference of
frame 1) gives the ground truth 0.0087 cm (single eval) and 0.0143 cm (group eval), the
spec's ≈ 0.009 / 0.014; the frozen pose gives MPJPE 0.418 / 0.215, hipADE 0.411 / 0.199 and
hipFDE 0.798 / 0.437 as in the spec. Averaging hipFDE per trial first would give 0.440
for group, so the spec's pooling over person-sequences is the one used.
"""

from __future__ import annotations

import numpy as np

from .errors import SceneError
from .skeleton import BONES, HIP, NUM_JOINTS, TOES

#: Toe height below which a moving toe counts as skating (cm).
FSE_HEIGHT_CM = 2.5
CM_PER_M = 100.0
_BONE_PARENTS = np.array([p for p, _ in BONES])
_BONE_CHILDREN = np.array([c for _, c in BONES])


def _check_sequence(positions: np.ndarray, what: str) -> np.ndarray:
    arr = np.asarray(positions, dtype=np.float64)
    if arr.ndim != 4 or arr.shape[2:] != (NUM_JOINTS, 3):
        raise SceneError(f"{what}: expected positions (N, T, 22, 3) in m, got shape {arr.shape}")
    if arr.shape[0] < 1 or arr.shape[1] < 2:
        raise SceneError(f"{what}: need >= 1 person and >= 2 frames, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise SceneError(f"{what}: contains NaN or inf")
    return arr


def bone_lengths(positions: np.ndarray) -> np.ndarray:
    """Lengths of the 21 bones: positions ``(..., 22, 3)`` (m) -> ``(..., 21)`` (m)."""
    pos = np.asarray(positions, dtype=np.float64)
    return np.linalg.norm(pos[..., _BONE_CHILDREN, :] - pos[..., _BONE_PARENTS, :], axis=-1)


def foot_skate_terms(positions: np.ndarray) -> np.ndarray:
    """Per toe-frame skating terms (cm): ``(N, T, 22, 3)`` m -> ``(N, T−1, 2)`` for frames 1…T−1."""
    toes = _check_sequence(positions, "foot_skate positions")[:, :, list(TOES), :] * CM_PER_M
    step = np.linalg.norm(toes[:, 1:, :, :2] - toes[:, :-1, :, :2], axis=-1)
    height = toes[:, 1:, :, 2]
    capped = np.minimum(height, FSE_HEIGHT_CM)  # the weight is 0 above H; avoids overflow
    weight = np.where(height < FSE_HEIGHT_CM, 2.0 - np.exp2(capped / FSE_HEIGHT_CM), 0.0)
    return step * weight


def foot_skate(positions: np.ndarray) -> float:
    """Foot-skating error (cm) of one sequence ``(N, T, 22, 3)`` m, mean over its toe-frames."""
    return float(foot_skate_terms(positions).mean())


def around_hip_errors(pred: np.ndarray, true: np.ndarray) -> np.ndarray:
    """Mean error (m) of the joints around the hip, one per predicted person-frame (frame 0
    excluded): positions ``(N, T, 22, 3)`` → ``(N * (T - 1),)``. The part of the error that
    the restoration alone decides (the hip's own path taken out)."""
    pred, true = np.asarray(pred), np.asarray(true)
    if pred.shape != true.shape:
        raise SceneError(f"predicted positions {pred.shape} and true {true.shape} differ in shape")
    pred = pred - pred[:, :, HIP : HIP + 1]
    true = true - true[:, :, HIP : HIP + 1]
    return np.linalg.norm(pred[:, 1:] - true[:, 1:], axis=-1).mean(-1).ravel()


class MetricAccumulator:
    """Pools the §7 metrics over trials: call ``add`` per trial, then ``result``."""

    def __init__(self) -> None:
        self._sums = dict.fromkeys(("mpjpe", "hip_ade", "hip_fde", "mble", "fse", "fse_gt"), 0.0)
        self.trials = 0
        self.sequences = 0
        self.person_frames = 0

    def add(self, pred: np.ndarray, true: np.ndarray) -> None:
        """Add one trial: predicted and recorded positions ``(N, T, 22, 3)`` in m.

        Frame 0 (the given frame) is excluded from every metric.
        """
        pred = _check_sequence(pred, "predicted positions")
        true = _check_sequence(true, "true positions")
        if pred.shape != true.shape:
            raise SceneError(
                f"predicted positions {pred.shape} and true positions {true.shape} differ in shape"
            )
        err = np.linalg.norm(pred[:, 1:] - true[:, 1:], axis=-1)  # (N, T-1, 22)
        bone_err = np.abs(bone_lengths(pred[:, 1:]) - bone_lengths(true[:, 1:]))
        self._sums["mpjpe"] += err.mean(axis=-1).sum()
        self._sums["hip_ade"] += err[..., HIP].sum()
        self._sums["hip_fde"] += err[:, -1, HIP].sum()
        self._sums["mble"] += bone_err.mean(axis=-1).sum()
        self._sums["fse"] += foot_skate_terms(pred).mean(axis=-1).sum()
        self._sums["fse_gt"] += foot_skate_terms(true).mean(axis=-1).sum()
        self.trials += 1
        self.sequences += pred.shape[0]
        self.person_frames += err.shape[0] * err.shape[1]

    def result(self) -> dict[str, float]:
        """Pooled metrics (m; FSE in cm) and counts; raises ``SceneError`` when empty."""
        if self.trials == 0:
            raise SceneError("no trials were added to the metric accumulator")
        frames = self.person_frames
        return {
            "mpjpe": float(self._sums["mpjpe"] / frames),
            "hip_ade": float(self._sums["hip_ade"] / frames),
            "hip_fde": float(self._sums["hip_fde"] / self.sequences),
            "mble": float(self._sums["mble"] / frames),
            "fse": float(self._sums["fse"] / frames),
            "fse_ground_truth": float(self._sums["fse_gt"] / frames),
            "trials": self.trials,
            "sequences": self.sequences,
            "person_frames": frames,
        }
