"""Skeleton ↔ inverted pendulum on a cart (IPM), the mapping 𝓜 of LDP (spec §3).

Units: metres, radians, seconds; world +z up, people face +x; 60 Hz.

* Cart ``c = (x, y, h)``: x, y = horizontal midpoint of the ankles (joints 16, 20);
  h = that midpoint's height at frame 0, held fixed for the whole sequence.
* Point mass = hip (joint 0); rod ``v = hip − c``, length ``l = |v|``, ``d = v / l``.
* One angle convention both ways: ``d(θ, φ) = (sin θ, −cos θ sin φ, cos θ cos φ)``,
  i.e. ``θ = asin(d_x)`` (lean towards +x is θ > 0) and ``φ = atan2(−d_y, d_z)``.

Generalized coordinates ``q = [x, y, θ, φ]``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .. import numerics
from ..errors import SceneError
from ..skeleton import ANKLES, DT, HIP, check_positions
from .backend import namespace


class LeanTrig(NamedTuple):
    """sin θ, cos θ, sin φ, cos φ of lean angles (...,) each, computed once (``lean_trig``)
    for the several terms of a step that need them."""

    st: object
    ct: object
    sp: object
    cp: object


def lean_trig(q) -> LeanTrig:
    """``LeanTrig`` of the lean angles θ = q[..., 2], φ = q[..., 3] of states q (..., 4)."""
    return angle_trig(q[..., 2], q[..., 3])


def angle_trig(theta, phi) -> LeanTrig:
    """``LeanTrig`` of angles θ, φ (...,)."""
    xp = namespace(theta, phi)
    return LeanTrig(xp.sin(theta), xp.cos(theta), xp.sin(phi), xp.cos(phi))


def direction(trig: LeanTrig):
    """Unit rod direction ``d(θ, φ)`` (..., 3) from the angles' ``LeanTrig``."""
    xp = namespace(trig.st, trig.cp)
    return xp.stack([trig.st, -trig.ct * trig.sp, trig.ct * trig.cp], axis=-1)


class PendulumTrajectory(NamedTuple):
    """IPM states mapped from a pose sequence.

    q: (..., T, 4) ``[x, y, θ, φ]``; rod_length: (..., T) m; cart_height: (...,) m.
    """

    q: np.ndarray
    rod_length: np.ndarray
    cart_height: np.ndarray


def rod_direction(theta, phi):
    """Unit rod direction ``d(θ, φ)``: (...,) angles → (..., 3)."""
    return direction(angle_trig(theta, phi))


def skeleton_to_pendulum(positions: np.ndarray, cart_height=None) -> PendulumTrajectory:
    """Map joint positions (..., T, 22, 3) m to IPM states.

    ``cart_height`` (...,) overrides the frame-0 ankle-midpoint height (used when a
    sequence continues from an earlier one).
    """
    pos = check_positions(positions, "skeleton_to_pendulum")
    if pos.ndim < 3:
        raise SceneError(
            f"skeleton_to_pendulum: expected a pose sequence (..., T, 22, 3), got {pos.shape}"
        )
    ankle_mid = 0.5 * (pos[..., ANKLES[0], :] + pos[..., ANKLES[1], :])  # (..., T, 3)
    h = ankle_mid[..., 0, 2] if cart_height is None else np.asarray(cart_height, dtype=float)
    cart = np.concatenate(
        [ankle_mid[..., :2], np.broadcast_to(h[..., None, None], ankle_mid[..., :1].shape)], axis=-1
    )
    rod = pos[..., HIP, :] - cart
    length = np.linalg.norm(rod, axis=-1)
    d = rod / length[..., None]
    theta = numerics.arcsin(np.clip(d[..., 0], -1.0, 1.0))
    phi = numerics.arctan2(-d[..., 1], d[..., 2])
    q = np.stack([cart[..., 0], cart[..., 1], theta, phi], axis=-1)
    return PendulumTrajectory(q=q, rod_length=length, cart_height=np.asarray(h))


def pendulum_to_hip(q, rod_length, cart_height):
    """Hip (point-mass) position ``c + l·d(θ, φ)``: q (..., 4), l (...), h (...) → (..., 3)."""
    xp = namespace(q, rod_length)
    d = rod_direction(q[..., 2], q[..., 3])
    cart = xp.stack([q[..., 0], q[..., 1], xp.zeros_like(q[..., 0]) + cart_height], axis=-1)
    length = rod_length + xp.zeros_like(q[..., 0])
    return cart + length[..., None] * d


def contact_point(q, distance, cart_height):
    """Point at ``distance`` m along the rod above the cart: q (..., 4) → (..., 3)."""
    return pendulum_to_hip(q, distance, cart_height)


def backward_velocities(q: np.ndarray, dt: float = DT, initial: str = "zero") -> np.ndarray:
    """Velocities by backward differences ``(q_t − q_{t−1}) / dt``: (..., T, k) → (..., T, k).

    ``initial`` sets frame 0: ``"zero"`` (people standing, the project default) or
    ``"lookahead"`` (``0.95·q̇_1``, as the original code did; uses frame 1).
    """
    qd = np.zeros_like(q)
    qd[..., 1:, :] = np.diff(q, axis=-2) / dt
    if initial == "lookahead":
        qd[..., 0, :] = 0.95 * qd[..., 1, :]
    elif initial != "zero":
        raise ValueError(f"initial velocity must be 'zero' or 'lookahead', got {initial!r}")
    return qd
