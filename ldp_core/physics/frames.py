"""Each person's own frame: heading from the pose, and IPM states seen from another frame.

Artist scenes simulate every person in their **own frame**: the world rotated about +z by
the person's heading ψ (the facing of the first pose, counter-clockwise from +x seen from
above), so that everyone faces local +x as the FZJ people do. The IPM equations and the
forces are then evaluated on local coordinates, which makes the whole prediction
equivariant under a rotation of the scene: rotating poses, positions and forces by α adds
α to every ψ and leaves every local quantity unchanged.

People interact across frames: ``state_in_frame`` expresses person j's IPM state in the
frame of person n (rotated by ``Δ = ψ_j − ψ_n`` relative to j's own), through the rod
direction ``d(θ, φ) = (sin θ, −cos θ sin φ, cos θ cos φ)`` — exact geometry, no
small-angle approximation. Where Δ is exactly 0 the state is passed through unchanged, so
scenes whose people share one frame (the dataset protocol, all ψ = 0) are bitwise the
same as without frames.

Units: m, rad, s; +z up. Shapes: ψ (..., N); states q, qd (..., 4) = [x, y, θ, φ].
Works on numpy arrays and torch tensors.
"""

from __future__ import annotations

import numpy as np

from .. import numerics
from .backend import namespace
from .mapping import LeanTrig, lean_trig

#: Right and left hip joints of the FZJ skeleton (right leg 14–17, left leg 18–21).
RIGHT_HIP, LEFT_HIP = 14, 18


def heading_from_pose(positions: np.ndarray) -> np.ndarray:
    """Facing ψ (rad) of poses (..., 22, 3): the right→left hip vector turned by −90°.

    FZJ people face +x (left hip towards +y), which gives ψ ≈ 0.
    """
    pos = np.asarray(positions, dtype=np.float64)
    side = pos[..., LEFT_HIP, :2] - pos[..., RIGHT_HIP, :2]
    return numerics.arctan2(-side[..., 0], side[..., 1])


def rotate_xy(v, psi):
    """Rotate the first two components of v (..., k ≥ 2) by ψ (...) about +z."""
    xp = namespace(v, psi)
    return _rotate(v, xp.cos(psi), xp.sin(psi))


def _rotate(v, c, s):
    """``rotate_xy`` by the angle whose cosine and sine are c, s (...)."""
    xp = namespace(v, c)
    x, y = v[..., 0], v[..., 1]
    x_new, y_new = c * x - s * y, s * x + c * y
    rest = [v[..., i] + 0 * x_new for i in range(2, v.shape[-1])]
    return xp.stack([x_new, y_new, *rest], axis=-1)


def _lean_in_rotated_frame(trig: LeanTrig, theta_d, phi_d, c, s):
    """Lean angles and rates of a rod (``LeanTrig`` of θ, φ; rates θ̇, φ̇), seen from a
    frame rotated by −Δ (i.e. the rod's horizontal part turned by +Δ; c, s = cos Δ, sin Δ):
    returns (θ', φ', θ̇', φ̇')."""
    xp = namespace(theta_d, c)
    st, ct, sp, cp = trig
    d = xp.stack([st, -ct * sp, ct * cp], axis=-1)
    # ḋ = ∂d/∂θ θ̇ + ∂d/∂φ φ̇
    dd = xp.stack(
        [ct * theta_d, st * sp * theta_d - ct * cp * phi_d, -st * cp * theta_d - ct * sp * phi_d],
        axis=-1,
    )
    d, dd = _rotate(d, c, s), _rotate(dd, c, s)
    th = xp.arcsin(xp.clip(d[..., 0], -1.0, 1.0))
    ph = xp.arctan2(-d[..., 1], d[..., 2])
    th_d = dd[..., 0] / xp.clip(xp.cos(th), 1e-9, None)
    den = xp.clip(d[..., 1] ** 2 + d[..., 2] ** 2, 1e-12, None)
    ph_d = (-dd[..., 1] * d[..., 2] + d[..., 1] * dd[..., 2]) / den
    return th, ph, th_d, ph_d


def state_in_frame(q, qd, psi_own, psi_to, trig: LeanTrig | None = None):
    """Express IPM states given in frames ψ_own in frames ψ_to (broadcasting).

    q, qd (..., 4) local to ψ_own; ψ_own, ψ_to (...). Cart position and velocity are
    rotated by ``ψ_own − ψ_to``; lean angles and rates are converted through the rod
    direction. Where ``ψ_own == ψ_to`` the input is returned bit for bit. trig: q's
    ``mapping.lean_trig`` where the caller has it.
    """
    xp = namespace(q, psi_own)
    delta = psi_own - psi_to + 0 * q[..., 0]
    same = delta == 0
    c, s = xp.cos(delta), xp.sin(delta)
    pos = _rotate(q[..., :2], c, s)
    vel = _rotate(qd[..., :2], c, s)
    trig = lean_trig(q) if trig is None else trig
    th, ph, th_d, ph_d = _lean_in_rotated_frame(trig, qd[..., 2], qd[..., 3], c, s)
    q_out = xp.stack([pos[..., 0], pos[..., 1], th, ph], axis=-1)
    qd_out = xp.stack([vel[..., 0], vel[..., 1], th_d, ph_d], axis=-1)
    return xp.where(same[..., None], q, q_out), xp.where(same[..., None], qd, qd_out)
