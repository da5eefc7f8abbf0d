"""Skeleton ↔ IPM mapping and the dynamics against the recorded FZJ Push data."""

import numpy as np
import pytest

from ldp_core.data import load_trials
from ldp_core.physics import dynamics as dyn
from ldp_core.physics.mapping import (
    backward_velocities,
    pendulum_to_hip,
    rod_direction,
    skeleton_to_pendulum,
)
from ldp_core.skeleton import DT


def test_angle_convention_round_trip():
    rng = np.random.default_rng(3)
    theta, phi = rng.uniform(-0.6, 0.6, 50), rng.uniform(-0.6, 0.6, 50)
    d = rod_direction(theta, phi)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0)
    np.testing.assert_allclose(np.arcsin(d[:, 0]), theta, atol=1e-12)
    np.testing.assert_allclose(np.arctan2(-d[:, 1], d[:, 2]), phi, atol=1e-12)
    # lean towards +x is θ > 0; lean towards −y is φ > 0
    assert rod_direction(np.array(0.1), np.array(0.0))[0] > 0
    assert rod_direction(np.array(0.0), np.array(0.1))[1] < 0


@pytest.mark.data
def test_pose_to_ipm_to_hip_reproduces_the_hip(data_dir):
    worst = 0.0
    for scenario in ("single", "group"):
        for trial in load_trials(data_dir, scenario):
            pend = skeleton_to_pendulum(trial.positions)
            hip = pendulum_to_hip(pend.q, pend.rod_length, pend.cart_height[:, None])
            worst = max(worst, float(np.abs(hip - trial.positions[:, :, 0]).max()))
    assert worst < 1e-3  # < 1 mm everywhere (it is exact up to rounding)


@pytest.mark.data
def test_inverse_dynamics_reproduces_single_person_push_rows(data_dir):
    """IPM state from the BVH, backward differences, zero initial velocity (data README)."""
    medians = []
    for trial in load_trials(data_dir, "single", "train"):
        pend = skeleton_to_pendulum(trial.positions[0])
        q = pend.q
        qd = backward_velocities(q)
        qdd = np.zeros_like(q)
        qdd[:-1] = (qd[1:] - qd[:-1]) / DT  # row t acts in step t → t+1
        d = trial.push.shape[0]
        force = dyn.inverse_dynamics(q[:d], qd[:d], qdd[:d], pend.rod_length[:d], trial.masses[0])
        rel = np.linalg.norm(force - trial.push, axis=-1) / np.linalg.norm(trial.push, axis=-1)
        medians.append(np.median(rel))
    median = float(np.median(medians))
    print(f"median relative error of inverse dynamics vs push rows: {median:.4%}")
    assert len(medians) == 32
    assert median < 0.015
    assert max(medians) < 0.05
