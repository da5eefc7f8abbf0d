"""Build batched rollout inputs from recorded trials (the evaluation / training protocol).

Protocol (spec §7): from frame 0 of every person, zero initial velocity (people
standing — the project default) and the dataset's push rows, predict frames 1 … T−1.
Dataset push rows replace the other forces of the pushed person inside the push
window (they were derived by inverse dynamics and already hold the person's reaction).
Scenes are padded to a common person count (``present`` = 0 for padding, placed far
away) and a common length (``valid`` marks real frames).

``batch_trials`` is a public boundary (evaluation, the predictor, artists' scenes): it
checks every trial once — joint positions ``(N, T, 22, 3)`` finite, masses ``(N,)`` finite
and > 0 kg, push rows ``(D, 4)`` finite, the hip away from the ankle midpoint — and
raises ``SceneError`` naming the trial, the person and the frame, instead of letting NaN
reach the physics.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..errors import SceneError
from ..skeleton import JOINT_NAMES, NUM_JOINTS, check_masses
from .mapping import PendulumTrajectory, backward_velocities, skeleton_to_pendulum
from .rollout import RolloutInput

PAD_OFFSET = 100.0  # m: padded people stand this far away, outside any neighbour radius


class TrialBatch(NamedTuple):
    """Rollout input plus ground truth of B trials.

    inputs: RolloutInput (B, N, ...); q_true, qd_true: (B, N, T, 4); rod_true: (B, N, T);
    cart_height: (B, N); valid: (B, T) real frames; lengths: (B,) frames per trial.
    """

    inputs: RolloutInput
    q_true: np.ndarray
    qd_true: np.ndarray
    rod_true: np.ndarray
    cart_height: np.ndarray
    valid: np.ndarray
    lengths: np.ndarray


def trial_pendulum(trial) -> PendulumTrajectory:
    """IPM trajectory of every person of a trial: q (N, T, 4), rod (N, T), h (N,)."""
    return skeleton_to_pendulum(trial.positions)


def check_trial(trial) -> PendulumTrajectory:
    """Validate one trial (see module docstring); return its IPM trajectory.

    Raises ``SceneError`` naming the trial and what is wrong (person, frame, joint).
    """
    name = getattr(trial, "name", "?")
    pos = np.asarray(trial.positions, dtype=np.float64)
    n = trial.num_people
    if pos.ndim != 4 or pos.shape[0] != n or pos.shape[1] < 1 or pos.shape[2:] != (NUM_JOINTS, 3):
        raise SceneError(
            f"trial {name}: expected joint positions of shape (N={n}, T, 22, 3), got {pos.shape}"
        )
    bad = np.argwhere(~np.isfinite(pos))
    if bad.size:
        person, frame, joint, axis = (int(i) for i in bad[0])
        what = "NaN" if np.isnan(pos[person, frame, joint, axis]) else "inf"
        raise SceneError(
            f"trial {name}: {what} in the pose of person {person} at frame {frame}, "
            f"joint {joint} ({JOINT_NAMES[joint]}) {'xyz'[axis]} "
            f"({len(bad)} non-finite values in all)"
        )
    check_masses(trial.masses, n, what=f"trial {name}: masses")
    push = np.asarray(trial.push, dtype=np.float64)
    if push.ndim != 2 or push.shape[1] != 4:
        raise SceneError(f"trial {name}: expected push rows of shape (D, 4), got {push.shape}")
    bad_rows = np.flatnonzero(~np.all(np.isfinite(push), axis=1))
    if bad_rows.size:
        row = int(bad_rows[0])
        raise SceneError(f"trial {name}: push row {row} is not finite: {push[row].tolist()}")
    with np.errstate(divide="ignore", invalid="ignore"):
        pend = skeleton_to_pendulum(pos)
    degenerate = np.argwhere(~np.isfinite(pend.q).all(axis=-1) | ~(pend.rod_length > 1e-6))
    if degenerate.size:
        person, frame = (int(i) for i in degenerate[0])
        raise SceneError(
            f"trial {name}: person {person} at frame {frame} has the hip at the ankle midpoint "
            "(rod length 0), which is not a standing pose"
        )
    return pend


def batch_trials(trials: Sequence, initial_velocity: str = "zero") -> TrialBatch:
    """Stack trials into one padded batch (see module docstring).

    Raises ``SceneError`` for an empty list or an invalid trial (``check_trial``).
    """
    if len(trials) == 0:
        raise SceneError("batch_trials: expected at least one trial, got none")
    pendulums = [check_trial(trial) for trial in trials]
    b = len(trials)
    n = max(t.num_people for t in trials)
    t_max = max(t.num_frames for t in trials)
    q0 = np.zeros((b, n, 4))
    qd0 = np.zeros((b, n, 4))
    rod0 = np.ones((b, n))
    mass = np.full((b, n), 70.0)
    push = np.zeros((b, n, t_max - 1, 4))
    replace = np.zeros((b, n, t_max - 1))
    present = np.zeros((b, n))
    q_true = np.zeros((b, n, t_max, 4))
    qd_true = np.zeros((b, n, t_max, 4))
    rod_true = np.ones((b, n, t_max))
    height = np.zeros((b, n))
    valid = np.zeros((b, t_max), dtype=bool)
    for i, trial in enumerate(trials):
        k, t = trial.num_people, trial.num_frames
        pend = pendulums[i]
        qd = backward_velocities(pend.q, initial=initial_velocity)
        q0[i, :k], qd0[i, :k], rod0[i, :k] = pend.q[:, 0], qd[:, 0], pend.rod_length[:, 0]
        mass[i, :k] = trial.masses
        d = min(trial.push.shape[0], t - 1)
        push[i, 0, :d] = trial.push[:d]
        replace[i, 0, :d] = 1.0
        present[i, :k] = 1.0
        q_true[i, :k, :t], qd_true[i, :k, :t] = pend.q, qd
        q_true[i, :k, t:] = pend.q[:, -1:]
        rod_true[i, :k, :t] = pend.rod_length
        rod_true[i, :k, t:] = pend.rod_length[:, -1:]
        height[i, :k] = pend.cart_height
        valid[i, :t] = True
        q0[i, k:, 0] = PAD_OFFSET * (1 + np.arange(n - k))
    inputs = RolloutInput(q0, qd0, rod0, mass, push, replace, present)
    lengths = np.array([t.num_frames for t in trials])
    return TrialBatch(inputs, q_true, qd_true, rod_true, height, valid, lengths)
