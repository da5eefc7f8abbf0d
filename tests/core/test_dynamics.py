"""The pendulum equations against analytic behaviour (no data needed)."""

import numpy as np
import pytest

from ldp_core.physics import dynamics as dyn
from ldp_core.physics.dynamics import PENDULUM_FRACTION
from ldp_core.skeleton import GRAVITY

MASS = np.array(70.0)
ROD = np.array(0.95)


def simulate(q, qd, steps, dt, force=None):
    force = np.zeros(4) if force is None else force
    energies = [dyn.energy(q, qd, ROD, MASS)]
    for _ in range(steps):
        q, qd = dyn.step(q, qd, ROD, MASS, force, dt)
        energies.append(dyn.energy(q, qd, ROD, MASS))
    return q, qd, np.array(energies)


def test_energy_conserved_to_integrator_accuracy_over_10s():
    # A hanging-like swing needs stable dynamics: start near upside-down (θ ≈ π) so the
    # pendulum oscillates under gravity with the cart free, for 10 s.
    q0 = np.array([0.0, 0.0, np.pi - 0.2, 0.1])
    qd0 = np.array([0.1, -0.05, 0.3, -0.2])
    drifts = []
    for dt in (1 / 600, 1 / 1200):
        _, _, e = simulate(q0, qd0, int(round(10 / dt)), dt)
        drifts.append(np.max(np.abs(e - e[0])) / abs(e[0]))
    assert drifts[0] < 5e-3
    # first-order integrator: halving dt about halves the energy error
    assert 1.6 < drifts[0] / drifts[1] < 2.5


def test_small_angle_motion_matches_linearised_cart_pendulum():
    # Linearised about upright with a free cart: θ̈ = g·M / (l·m_c) · θ, so
    # θ(t) = θ₀ cosh(λ t) with λ² = g / (l (1 − m_p / M)). Same for φ.
    lam = np.sqrt(GRAVITY / (ROD * (1 - PENDULUM_FRACTION)))
    theta0, phi0, dt, t_end = 1e-5, -2e-5, 1 / 6000, 0.5
    q = np.array([0.0, 0.0, theta0, phi0])
    qd = np.zeros(4)
    q, qd, _ = simulate(q, qd, int(round(t_end / dt)), dt)
    expected = np.cosh(lam * t_end)
    assert q[2] / theta0 == pytest.approx(expected, rel=2e-3)
    assert q[3] / phi0 == pytest.approx(expected, rel=2e-3)
    # cart recoils opposite to the lean: x = −(m_p l / M) θ (momentum conservation)
    assert q[0] == pytest.approx(-PENDULUM_FRACTION * ROD * (q[2] - theta0), rel=1e-2)


def test_inverse_dynamics_inverts_forward_dynamics_batched():
    rng = np.random.default_rng(0)
    q = rng.normal(0, 0.2, (5, 4))
    qd = rng.normal(0, 0.5, (5, 4))
    rod = rng.uniform(0.85, 1.05, 5)
    mass = rng.uniform(50, 120, 5)
    force = rng.normal(0, 50, (5, 4))
    qdd = dyn.accelerations(q, qd, rod, mass, force)
    np.testing.assert_allclose(dyn.inverse_dynamics(q, qd, qdd, rod, mass), force, atol=1e-9)


def test_mass_matrix_is_kinetic_energy_hessian():
    rng = np.random.default_rng(1)
    q = rng.normal(0, 0.3, 4)
    qd = rng.normal(0, 0.7, 4)
    m = dyn.mass_matrix(q, ROD, MASS)
    kinetic = dyn.energy(q, qd, ROD, MASS) - dyn.energy(q, np.zeros(4), ROD, MASS)
    assert 0.5 * qd @ m @ qd == pytest.approx(kinetic, rel=1e-12)
    np.testing.assert_allclose(m, m.T)
    assert np.all(np.linalg.eigvalsh(m) > 0)
