"""The balance frame of the artist self-force: exact rotation equivariance, smooth fade."""

import numpy as np

from ldp_core.physics.frames import state_in_frame
from ldp_core.physics.mapping import pendulum_to_hip
from ldp_core.physics.self_frame import (
    FRAME_EPS,
    balance_features,
    balance_force,
    balance_frame,
    lean_aligned,
    rod_kinematics,
    standing_rod,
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


def _sagittal(rod, lean, offset, speed):
    """Rod vector and hip velocity (relative to the cart) (3,) of a person whose standing
    lean is ``lean`` rad forward (+x), moved ``offset`` m along x from it at ``speed`` m/s."""
    p0 = rod * np.array([np.sin(lean), 0.0, np.cos(lean)])
    x = p0[0] + offset
    p = np.array([x, 0.0, np.sqrt(rod**2 - x**2)])
    return p0, p, np.array([speed, 0.0, -x * speed / p[2]])


def test_lean_aligned_changes_nothing_for_a_push_from_behind():
    """Falling forward along the standing lean (the training data's pushes): the view is
    the identity whatever the frame's size."""
    p0, p, v = _sagittal(1.0, 0.05, 0.12, 0.8)
    for size in (0.3, 1.0):
        frame = np.array([size, 0.0])
        pa, va = lean_aligned((p, v), p0, frame)
        np.testing.assert_allclose(pa, p, atol=1e-12)
        np.testing.assert_allclose(va, v, atol=1e-12)


def test_lean_aligned_gives_a_fall_to_the_front_the_view_of_one_to_the_back():
    """A fall backwards (pushed from the front) by the same horizontal offset and speed as
    a fall forwards reads, in its balance frame, exactly as the forward one does: the same
    rod height and vertical speed, which without the view differ by the standing lean's
    slope (2·θ₀·offset: here 1.2 cm and 0.08 m/s)."""
    mass = np.array(75.0)
    p0, p_f, v_f = _sagittal(1.0, 0.05, 0.12, 0.8)
    _, p_b, v_b = _sagittal(1.0, 0.05, -0.12, -0.8)
    forward, backward = np.array([1.0, 0.0]), np.array([-1.0, 0.0])
    q = np.zeros(4)

    def features(kinematics, frame):
        return balance_features(q, q, np.array(1.0), mass, frame, None, kinematics, p0)

    seen_f = features(lean_aligned((p_f, v_f), p0, forward), forward)
    seen_b = features(lean_aligned((p_b, v_b), p0, backward), backward)
    np.testing.assert_allclose(seen_b, seen_f, atol=1e-12)
    raw_b = features((p_b, v_b), backward)
    assert abs(raw_b[2] - seen_f[2]) > 0.01 and abs(raw_b[7] - seen_f[7]) > 0.05


def test_lean_aligned_fades_out_at_rest_and_keeps_the_features_invariant():
    """At a zero frame (a person at rest) the view is the identity, and the standing pose
    itself reads as the standing lean turned onto the frame; turning everything about the
    vertical leaves the features of the view unchanged."""
    q, qd, rod, rest, mass = states()
    kin = rod_kinematics(q, qd, rod)
    p0 = standing_rod(rest, rod)
    pa, va = lean_aligned(kin, p0, np.zeros((len(q), 2)))
    np.testing.assert_allclose(pa, kin[0])
    np.testing.assert_allclose(va, kin[1])
    frame = balance_frame(q, qd, rod, rest, rod)
    unit = frame / np.linalg.norm(frame, axis=-1, keepdims=True)
    at_rest, still = lean_aligned(rod_kinematics(rest, 0 * qd, rod), p0, unit)
    np.testing.assert_allclose(at_rest[:, :2], np.linalg.norm(p0[:, :2], axis=-1)[:, None] * unit)
    np.testing.assert_allclose(at_rest[:, 2], p0[:, 2])
    np.testing.assert_allclose(still, 0.0, atol=1e-12)
    psi, zero = 0.9, np.zeros(len(q))
    q2, qd2 = state_in_frame(q, qd, zero, zero - psi)
    rest2, _ = state_in_frame(rest, 0 * rest, zero, zero - psi)
    f2 = balance_frame(q2, qd2, rod, rest2, rod)
    view1 = lean_aligned(kin, p0, frame)
    view2 = lean_aligned(rod_kinematics(q2, qd2, rod), standing_rod(rest2, rod), f2)
    np.testing.assert_allclose(balance_features(q2, qd2, rod, mass, f2, None, view2),
                               balance_features(q, qd, rod, mass, frame, None, view1),
                               atol=1e-9)  # fmt: skip
