"""The single physics implementation under torch: same numbers, finite gradients."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from ldp_core.physics import dynamics as dyn  # noqa: E402
from ldp_core.physics.rollout import PhysicsConfig, RolloutInput, rollout  # noqa: E402
from ldp_core.training.ipm_model import IPMNets, TorchLearnedForces  # noqa: E402


def scene(n, steps, lib):
    rng = np.random.default_rng(4)
    q0 = np.zeros((2, n, 4))
    q0[..., 0] = -0.35 * np.arange(n)
    q0[..., 2] = 0.05 + rng.normal(0, 0.01, (2, n))
    push = np.zeros((2, n, steps, 4))
    push[:, 0, :8] = [300.0, 0.0, 250.0, 0.0]
    replace = np.zeros((2, n, steps))
    replace[:, 0, :8] = 1
    arrays = (q0, np.zeros_like(q0), np.full((2, n), 0.95), np.full((2, n), 75.0), push,
              replace, np.ones((2, n)))  # fmt: skip
    if lib == "torch":
        arrays = tuple(torch.tensor(a, dtype=torch.float64) for a in arrays)
    return RolloutInput(*arrays)


def test_torch_and_numpy_steps_agree():
    rng = np.random.default_rng(5)
    q, qd = rng.normal(0, 0.2, (6, 4)), rng.normal(0, 0.5, (6, 4))
    rod, mass, force = rng.uniform(0.9, 1.0, 6), rng.uniform(50, 100, 6), rng.normal(0, 40, (6, 4))
    ref = dyn.step(q, qd, rod, mass, force)
    got = dyn.step(*(torch.tensor(a) for a in (q, qd, rod, mass, force)))
    for a, b in zip(ref, got, strict=True):
        np.testing.assert_allclose(b.numpy(), a, rtol=1e-12, atol=1e-12)


def test_group_rollout_torch_matches_numpy():
    ref = rollout(scene(4, 60, "numpy"), 60, config=PhysicsConfig())
    got = rollout(scene(4, 60, "torch"), 60, config=PhysicsConfig())
    np.testing.assert_allclose(got.q.numpy(), ref.q, atol=1e-9)


def test_gradients_through_100_steps_are_finite():
    inp = scene(3, 100, "torch")
    q0 = inp.q0.clone().requires_grad_(True)
    out = rollout(inp._replace(q0=q0), 100, config=PhysicsConfig())
    out.q[..., -1, :].sum().backward()
    assert torch.isfinite(q0.grad).all() and q0.grad.abs().sum() > 0


def test_interaction_mlp_receives_gradients_through_the_rollout():
    torch.manual_seed(0)
    nets = IPMNets().double()
    for p in nets.interaction.net.parameters():  # leave the zero init so outputs matter
        torch.nn.init.normal_(p, std=0.05)
    inp = scene(4, 40, "torch")
    out = rollout(inp, 40, TorchLearnedForces(nets), PhysicsConfig())
    # Loss on the people who were not pushed: they only move through interaction.
    out.q[:, 1:, -1, 0].sum().backward()
    grads = [p.grad for p in nets.interaction.parameters() if p.requires_grad]
    assert all(g is not None for g in grads)
    assert sum(float(g.abs().sum()) for g in grads) > 1e-6


@pytest.mark.parametrize("people", [1, 4])
def test_unpushed_people_stay_still_with_learned_forces(people):
    torch.manual_seed(1)
    nets = IPMNets().double()
    for p in nets.parameters():  # arbitrary non-zero networks
        torch.nn.init.normal_(p, std=0.1)
    inp = scene(people, 90, "torch")
    inp = inp._replace(push=torch.zeros_like(inp.push), replace=torch.zeros_like(inp.replace))
    with torch.no_grad():
        out = rollout(inp, 90, TorchLearnedForces(nets), PhysicsConfig())
    assert float((out.q - inp.q0[:, :, None]).abs().max()) < 1e-9
    assert float((out.rod - inp.rod0[..., None]).abs().max()) < 1e-9
