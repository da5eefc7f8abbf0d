"""Equations of motion of the inverted pendulum on a cart (spec §4), written once.

Generalized coordinates ``q = [x, y, θ, φ]`` (m, m, rad, rad), velocities ``qd``
(m/s, rad/s), rod length ``l`` (m), body mass ``M`` (kg): cart ``m_c = 0.1 M``,
pendulum ``m_p = 0.9 M``. Generalized forces are (N, N, N·m, N·m). All functions
broadcast over leading (batch / people) axes and accept numpy arrays or torch
tensors (see ``backend``); ``M q̈ = F − C − G`` is solved per person.
"""

from __future__ import annotations

from ..skeleton import DT, GRAVITY
from .backend import namespace
from .mapping import LeanTrig, lean_trig

CART_FRACTION = 0.1
PENDULUM_FRACTION = 0.9


def _parts(q, l, mass, trig: LeanTrig | None = None):
    xp = namespace(q, l, mass)
    st, ct, sp, cp = lean_trig(q) if trig is None else trig
    return xp, st, ct, sp, cp, PENDULUM_FRACTION * mass, mass


def mass_matrix(q, l, mass, trig: LeanTrig | None = None):
    """Inertia matrix ``M(q, l)``: q (..., 4), l (...), mass (...) → (..., 4, 4); trig: q's
    ``mapping.lean_trig`` where the caller has it (every function here takes it)."""
    xp, st, ct, sp, cp, mp, m = _parts(q, l, mass, trig)
    z = xp.zeros_like(st)
    m = m + z
    a, b, c = mp * l * ct, mp * l * st * sp, -mp * l * ct * cp
    rows = [
        [m, z, a, z],
        [z, m, b, c],
        [a, b, mp * l * l + z, z],
        [z, c, z, mp * l * l * ct * ct],
    ]
    return xp.stack([xp.stack(r, axis=-1) for r in rows], axis=-2)


def coriolis(q, qd, l, mass, trig: LeanTrig | None = None):
    """Velocity terms ``C(q, q̇, l)``: (..., 4)."""
    xp, st, ct, sp, cp, mp, _ = _parts(q, l, mass, trig)
    td, pd = qd[..., 2], qd[..., 3]
    return xp.stack(
        [
            -mp * l * st * td * td,
            mp * l * (2 * st * cp * td * pd + ct * sp * (td * td + pd * pd)),
            mp * l * l * st * ct * pd * pd,
            -2 * mp * l * l * st * ct * td * pd,
        ],
        axis=-1,
    )


def gravity(q, l, mass, trig: LeanTrig | None = None):
    """Gravity terms ``G(q, l)`` (the gradient of the potential): (..., 4)."""
    xp, st, ct, sp, cp, mp, _ = _parts(q, l, mass, trig)
    z = xp.zeros_like(st)
    return xp.stack([z, z, -mp * GRAVITY * l * st * cp, -mp * GRAVITY * l * ct * sp], axis=-1)


def accelerations(q, qd, l, mass, force, trig: LeanTrig | None = None):
    """Forward dynamics ``q̈ = M⁻¹ (F − C − G)``: (..., 4)."""
    xp = namespace(q, qd, force)
    trig = lean_trig(q) if trig is None else trig
    rhs = force - coriolis(q, qd, l, mass, trig) - gravity(q, l, mass, trig)
    return xp.solve(mass_matrix(q, l, mass, trig), rhs)


def step(q, qd, l, mass, force, dt: float = DT, trig: LeanTrig | None = None):
    """One semi-implicit Euler step: ``q̇ ← q̇ + dt·q̈``, ``q ← q + dt·q̇``. Returns (q, qd)."""
    qd_next = qd + dt * accelerations(q, qd, l, mass, force, trig)
    return q + dt * qd_next, qd_next


def inverse_dynamics(q, qd, qdd, l, mass):
    """Generalized force that produces ``q̈``: ``M q̈ + C + G`` (..., 4)."""
    xp = namespace(q, qd, qdd)
    mq = xp.sum(mass_matrix(q, l, mass) * qdd[..., None, :], axis=-1)
    return mq + coriolis(q, qd, l, mass) + gravity(q, l, mass)


def energy(q, qd, l, mass):
    """Total mechanical energy (J) relative to the cart height: (...,)."""
    xp, st, ct, sp, cp, mp, m = _parts(q, l, mass)
    xd, yd, td, pd = qd[..., 0], qd[..., 1], qd[..., 2], qd[..., 3]
    vx = xd + l * ct * td
    vy = yd + l * st * sp * td - l * ct * cp * pd
    vz = -l * st * cp * td - l * ct * sp * pd
    cart_ke = 0.5 * (m - mp) * (xd * xd + yd * yd)
    return cart_ke + 0.5 * mp * (vx * vx + vy * vy + vz * vz) + mp * GRAVITY * l * ct * cp
