"""The balance frame of the artist self-force: exact rotation equivariance, smooth fade."""

import numpy as np

from ldp_core.physics.frames import state_in_frame
from ldp_core.physics.mapping import pendulum_to_hip
from ldp_core.physics.self_frame import (
    FRAME_EPS,
    balance_features,
    balance_force,
    balance_frame,
    rod_kinematics,
)


def states(n=16, seed=0):
    rng = np.random.default_rng(seed)
    q = np.column_stack([rng.normal(0, 1, n), rng.normal(0, 1, n), rng.normal(0.05, 0.2, n),
                         rng.normal(0, 0.2, n)])  # fmt: skip
    qd = rng.normal(0, 0.6, (n, 4))
    rod = rng.uniform(0.9, 1.05, n)
    rest = np.column_stack([np.zeros(n), np.zeros(n), rng.normal(0.05, 0.02, n),
                            rng.normal(0, 0.02, n)])  # fmt: skip
    return q, qd, rod, rest, rng.uniform(50, 110, n)


def test_hip_velocity_is_the_derivative_of_the_hip():
    q, qd, rod, _, _ = states()
    dt = 1e-6
    hip0 = pendulum_to_hip(q, rod, 0.0)
    hip1 = pendulum_to_hip(q + dt * qd, rod, 0.0)
    _, v = rod_kinematics(q, qd, rod)
    numeric = (hip1 - hip0) / dt - np.column_stack([qd[:, :2], np.zeros(len(q))])
    np.testing.assert_allclose(v, numeric, atol=1e-5)


def test_features_are_invariant_and_forces_turn_with_the_person():
    """Turning the whole state about the vertical leaves the features unchanged and turns
    the Cartesian force of any network output with it (generalized forces compared through
    the work they do on the same motion)."""
    q, qd, rod, rest, mass = states()
    psi = 1.234
    zero = np.zeros(len(q))
    q2, qd2 = state_in_frame(q, qd, zero, zero - psi)  # the same people turned by +psi
    rest2, _ = state_in_frame(rest, 0 * rest, zero, zero - psi)
    f1 = balance_frame(q, qd, rod, rest, rod)
    f2 = balance_frame(q2, qd2, rod, rest2, rod)
    x1 = balance_features(q, qd, rod, mass, f1)
    x2 = balance_features(q2, qd2, rod, mass, f2)
    np.testing.assert_allclose(x1, x2, atol=1e-9)
    out = np.random.default_rng(3).normal(0, 50, (len(q), 6))
    g1, dl1 = balance_force(out, f1, q, rod)
    g2, dl2 = balance_force(out, f2, q2, rod)
    np.testing.assert_allclose(dl1, dl2)
    # Power Q·q̇ of a force on the same motion is frame-independent.
    np.testing.assert_allclose(np.sum(g1 * qd, -1), np.sum(g2 * qd2, -1), atol=1e-6)
    # The cart's horizontal force turns by psi.
    c, s = np.cos(psi), np.sin(psi)
    turned = np.column_stack([c * g1[:, 0] - s * g1[:, 1], s * g1[:, 0] + c * g1[:, 1]])
    np.testing.assert_allclose(g2[:, :2], turned, atol=1e-8)


def test_frame_fades_to_zero_at_rest_and_is_unit_far_from_it():
    q, qd, rod, rest, _ = states()
    at_rest = balance_frame(rest, 0 * qd, rod, rest, rod)
    np.testing.assert_allclose(at_rest, 0.0, atol=1e-12)
    far = balance_frame(q, 50 * qd, rod, rest, rod)
    norm = np.linalg.norm(far, axis=-1)
    assert np.all(norm > 0.99) and np.all(norm <= 1.0)
    assert FRAME_EPS > 0


def test_relative_features_see_the_standing_pose_as_zero_and_stay_invariant():
    """``balance_relative``: the standing pose's own rod vector reads as zero (a push from
    the front meets the same standing lean as one from behind), velocities are untouched,
    and turning everything about the vertical still leaves the features unchanged."""
    q, qd, rod, rest, mass = states()
    frame = balance_frame(q, qd, rod, rest, rod)
    stand = (rest, rod)
    rest_features = balance_features(rest, 0 * qd, rod, mass, frame, stand)
    np.testing.assert_allclose(rest_features[:, :8], 0.0, atol=1e-12)
    plain = balance_features(q, qd, rod, mass, frame)
    rel = balance_features(q, qd, rod, mass, frame, stand)
    np.testing.assert_allclose(rel[:, 3:], plain[:, 3:])
    assert np.abs(rel[:, :3] - plain[:, :3]).max() > 1e-3
    psi, zero = -0.7, np.zeros(len(q))
    q2, qd2 = state_in_frame(q, qd, zero, zero - psi)
    rest2, _ = state_in_frame(rest, 0 * rest, zero, zero - psi)
    f2 = balance_frame(q2, qd2, rod, rest2, rod)
    np.testing.assert_allclose(balance_features(q2, qd2, rod, mass, f2, (rest2, rod)), rel,
                               atol=1e-9)  # fmt: skip
