"""Forces without learned parameters: Jacobians, gradients, sign tables, still bystanders."""

import numpy as np
import pytest

from ldp_core.physics import constants as K
from ldp_core.physics import forces
from ldp_core.physics.mapping import contact_point
from ldp_core.physics.rollout import PhysicsConfig, RolloutInput, rollout


def test_push_generalized_force_is_jacobian_transpose():
    rng = np.random.default_rng(2)
    q = rng.normal(0, 0.3, 4)
    force = rng.normal(0, 100, 3)
    s, h, eps = 1.2, 0.08, 1e-6
    jac = np.zeros((3, 4))
    for k in range(4):
        dq = np.zeros(4)
        dq[k] = eps
        jac[:, k] = (contact_point(q + dq, s, h) - contact_point(q - dq, s, h)) / (2 * eps)
    np.testing.assert_allclose(forces.push_to_generalized(force, s, q), jac.T @ force, atol=1e-6)


def potential(q, qd, dt, u=K.REPULSION_U, sigma=K.REPULSION_SIGMA):
    r = q[0, :2] - q[1, :2]
    w = dt * (qd[1, :2] - qd[0, :2])
    a = np.linalg.norm(r) + np.linalg.norm(r - w)
    b = 0.5 * np.sqrt(a * a - w @ w)
    return u * np.exp(-b / sigma)


def test_repulsion_is_minus_gradient_of_potential():
    q = np.array([[0.3, 0.1, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    qd = np.array([[0.2, -0.1, 0, 0], [0.9, 0.3, 0, 0]])
    mask = forces.neighbours(q)
    f = forces.repulsion(q, qd, mask, 1 / 60, gated=False)
    eps = 1e-7
    grad = np.zeros(2)
    for k in range(2):
        dq = np.zeros_like(q)
        dq[0, k] = eps
        grad[k] = (potential(q + dq, qd, 1 / 60) - potential(q - dq, qd, 1 / 60)) / (2 * eps)
    np.testing.assert_allclose(f[0, :2], -grad, rtol=1e-5)
    assert f[0, 0] > 0  # person 0 is ahead (+x): pushed further ahead
    np.testing.assert_allclose(f[..., 2:], 0)


def test_neighbours_respect_radius_and_exclude_self():
    q = np.zeros((3, 4))
    q[1, 0], q[2, 0] = 0.4, 1.0
    mask = forces.neighbours(q)
    assert mask.tolist() == [[False, True, False], [True, False, False], [False, False, False]]


def test_interaction_torques_follow_sign_table():
    # n = 0 leans forward (label 1), neighbour j = 1 is behind and upright (label 0): table
    # θ[1][0]['back'] = 0; n = 1 (upright) sees j = 0 ahead leaning forward: θ[0][1]['fore'] = 0.
    # n leaning back (label 2) with an upright neighbour behind: θ[2][0]['back'] = +1.
    q = np.array([[0.3, 0.0, -0.2, 0.0], [0.0, 0.0, 0.0, 0.0]])
    tau = forces.interaction_torques(q, forces.neighbours(q))
    assert tau[0, 2] == K.K_THETA * K.THETA_SIGNS[2][0][1]
    assert tau[1, 2] == K.K_THETA * K.THETA_SIGNS[0][2][0]
    assert tau[1, 2] == -K.K_THETA


@pytest.mark.data
def test_sign_tables_equal_reference_constants(data_dir):
    import json

    ref = json.loads((data_dir / "reference_constants.json").read_text())
    tables = ref["interaction_angle_direction_tables"]
    for name, ours in (("theta", K.THETA_SIGNS), ("phi", K.PHI_SIGNS)):
        for a in range(3):
            for b in range(3):
                entry = tables[name][str(a)][str(b)]
                assert (entry["fore"], entry["back"]) == ours[a][b], (name, a, b)
    stats = ref["interaction_mlp_input_standardization"]
    np.testing.assert_allclose(stats["avg"], K.INTERACTION_MEAN)
    np.testing.assert_allclose(stats["std"], K.INTERACTION_STD)


def standing_group(n, spacing=0.35, lean=0.05):
    q0 = np.zeros((1, n, 4))
    q0[0, :, 0] = -spacing * np.arange(n)
    q0[0, :, 2] = lean
    q0[0, :, 3] = -0.01
    return RolloutInput(
        q0=q0,
        qd0=np.zeros_like(q0),
        rod0=np.full((1, n), 0.95),
        mass=np.linspace(60, 110, n)[None],
        push=np.zeros((1, n, 120, 4)),
        replace=np.zeros((1, n, 120)),
        present=np.ones((1, n)),
    )


@pytest.mark.parametrize("people", [1, 5])
def test_unpushed_people_stay_still(people):
    inp = standing_group(people)
    out = rollout(inp, 120, config=PhysicsConfig())
    drift = np.abs(out.q - inp.q0[:, :, None, :]).max()
    assert drift < 1e-9


def test_pushed_person_moves_forward_and_recovers():
    inp = standing_group(1)
    push = inp.push.copy()
    push[0, 0, :10] = forces.push_to_generalized(np.array([150.0, 0, 0]), 1.3, inp.q0[0, 0])
    out = rollout(inp._replace(push=push), 120)
    theta = out.q[0, 0, :, 2]
    assert theta.max() > inp.q0[0, 0, 2] + 0.02  # leans forward under the push
    assert out.q[0, 0, -1, 0] > 0.01  # the cart is carried forward
    assert np.all(np.isfinite(out.q)) and abs(theta[-1] - inp.q0[0, 0, 2]) < theta.max() - 0.05


def test_group_physics_is_left_right_symmetric():
    """Mirroring y and φ (and F_y, τ_φ) mirrors the whole group rollout: the basis of the
    mirror augmentation in training, and a check on the φ sign table."""
    rng = np.random.default_rng(7)
    inp = standing_group(4, spacing=0.3)
    q0 = inp.q0.copy()
    q0[..., 1] = rng.normal(0, 0.1, 4)
    q0[..., 2:] += rng.normal(0, 0.15, (1, 4, 2))
    push = inp.push.copy()
    push[0, 0, :12] = [250.0, 60.0, 200.0, -40.0]
    inp = inp._replace(q0=q0, push=push, replace=(push[..., 0] != 0) * 1.0)
    flip = np.array([1.0, -1.0, 1.0, -1.0])
    mirrored = inp._replace(q0=q0 * flip, push=push * flip)
    a, b = rollout(inp, 100), rollout(mirrored, 100)
    assert np.abs(a.q[..., 3]).max() > 0.1  # the sideways lean matters in this scene
    np.testing.assert_allclose(b.q, a.q * flip, atol=1e-9)


def test_interaction_torques_survive_a_nan_lean():
    """A rollout that blew up (NaN lean) must not crash the sign-table lookup with an
    IndexError (the label of NaN was NaN, cast to a huge negative index)."""
    import numpy as np

    from ldp_core.physics.forces import interaction_torques_pairs

    q = np.zeros((1, 2, 4))
    q[0, 1, 0] = 0.3
    q[0, 0, 2] = np.nan
    mask = np.array([[[0.0, 1.0], [1.0, 0.0]]])
    tau = interaction_torques_pairs(q[:, :, None, :], q[:, None, :, :], mask)
    assert tau.shape == (1, 2, 4)
