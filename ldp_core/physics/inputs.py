"""Build batched rollout inputs from recorded trials (the evaluation / training protocol).

Protocol (spec §7): from frame 0 of every person, zero initial velocity (people
standing — the project default) and the dataset's push rows, predict frames 1 … T−1.
Dataset push rows replace the other forces of the pushed person inside the push
window (they were derived by inverse dynamics and already hold the person's reaction).
Scenes are padded to a common person count (``present`` = 0 for padding, placed far
away) and a common length (``valid`` marks real frames).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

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


def batch_trials(trials: Sequence, initial_velocity: str = "zero") -> TrialBatch:
    """Stack trials into one padded batch (see module docstring)."""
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
        pend = trial_pendulum(trial)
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
