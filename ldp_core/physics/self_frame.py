"""The balance frame of the artist self-force: learned balance that turns with the push.

The artist self-force (``PhysicsConfig.balance_frame``) is a network that sees each
person's pendulum in the **balance frame**: the horizontal frame whose x axis points where
the body falls to — the offset of the capture point (extrapolated centre of mass, Hof
2008) from where it is when the person stands,

    u = (p_xy + v_hip,xy / ω₀) − p₀,xy,   ω₀ = √(g / l),

with ``p = hip − cart`` the rod vector and ``p₀`` its value in the standing pose. The
features are Cartesian vectors turned into that frame, the network answers with Cartesian
forces in it (a horizontal force on the cart, a 3-D force on the point mass, and the rod's
length change), and those are turned back. Turning a person's whole motion about the
vertical therefore turns the learned force with it, exactly (rotation equivariance by
construction): a push from the side gets the reaction of a push from behind, along the
push. Trained on pushes from behind, this is the only way the side and front get a
reaction at all (the data has none).

The network is also **mirror-symmetric by construction**: it is run on the features and on
their mirror image about the frame's x axis (every y component negated), and the mirrored
answer is mirrored back and averaged in (``mirror``), so that a push to the left and one
to the right are mirror images (an LSTM trained on pushes from behind answered the two
sides differently by a factor of 5 in travel).

The frame is ``(cos α, sin α) = u / √(|u|² + ε²)``: the rotation fades to zero for
perturbations well below ε = ``FRAME_EPS`` m, so the learned force fades smoothly to
nothing there (the PD balance holds small sways) and is continuous everywhere, with no
division by zero.

Features (..., 9), in the balance frame: ``[p_x, p_y, p_z, ẋ_c, ẏ_c, v_x, v_y, v_z, M]``
— rod vector (m; with ``PhysicsConfig.balance_relative`` relative to the standing pose's,
``p − p₀``), cart velocity (m/s), hip velocity relative to the cart (m/s), mass (kg);
with ``PhysicsConfig.push_input`` a 10th: the size of the push acting on the person now
(N, ``with_push``) — rotation- and mirror-invariant, so both symmetries still hold; the
rest twin sees no push (its answer is the standing person's), so somebody never pushed and
never touched still gets exactly no learned force.
Network outputs (..., 6) in the balance frame: ``[F_cart,x, F_cart,y, F_hip,x, F_hip,y,
F_hip,z, Δl]`` (N, m per step). Works on numpy and torch.
"""

from __future__ import annotations

from .backend import namespace
from .forces import push_to_generalized
from .mapping import LeanTrig, direction, lean_trig

G = 9.81
FRAME_EPS = 0.02  # m: capture-point offset below which the learned force fades out
NUM_FEATURES = 9
NUM_OUTPUTS = 6
#: Signs that mirror features / outputs about the frame's x axis (y components negated).
MIRROR_FEATURES = (1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0, 1.0, 1.0)
MIRROR_OUTPUTS = (1.0, -1.0, 1.0, -1.0, 1.0, 1.0)
#: ``MIRROR_FEATURES`` with the push's size (``with_push``), which a mirror leaves alone.
MIRROR_FEATURES_PUSH = (*MIRROR_FEATURES, 1.0)
PUSH_SOFTENING = 1.0  # N: the push's size is √(|F|² + s²) − s, smooth at zero


def balance_inputs(config) -> int:
    """Number of network inputs under a ``rollout.PhysicsConfig``: 9, or 10 with the push's
    size (``push_input``)."""
    return NUM_FEATURES + (1 if config.push_input else 0)


def with_push(features, push_force):
    """features (..., 9) with the size of the push acting now appended (..., 10): push_force
    (..., 3) N in the person's own axes (None = no push), its size √(|F|² + s²) − s
    (``PUSH_SOFTENING`` s: zero without a push, with a finite gradient there)."""
    xp = namespace(features, push_force)
    if push_force is None:
        size = 0 * features[..., :1]
    else:
        s = PUSH_SOFTENING
        size = xp.sqrt(xp.sum(push_force * push_force, axis=-1)[..., None] + s * s) - s
    return xp.concat([features, size], axis=-1)


def mirror(x, signs):
    """x (..., k) mirrored about the balance frame's x axis with ``signs`` (k,)."""
    xp = namespace(x)
    return x * xp.asarray(signs, like=x)


def rod_kinematics(q, qd, rod, trig: LeanTrig | None = None):
    """Rod vector p = hip − cart (..., 3) m and the hip's velocity relative to the cart
    (..., 3) m/s from q, qd (..., 4) and rod (...) m (``l̇`` neglected, as in the dynamics);
    trig: q's ``mapping.lean_trig`` where the caller has it."""
    xp = namespace(q, qd)
    thd, phd = qd[..., 2], qd[..., 3]
    trig = lean_trig(q) if trig is None else trig
    st, ct, sp, cp = trig
    p = rod[..., None] * direction(trig)
    d_th = xp.stack([ct, st * sp, -st * cp], axis=-1)
    d_ph = xp.stack([0 * ct, -ct * cp, -ct * sp], axis=-1)
    v = rod[..., None] * (d_th * thd[..., None] + d_ph * phd[..., None])
    return p, v


def standing_rod(q_rest, rod_rest, trig: LeanTrig | None = None):
    """The standing pose's rod vector p₀ (..., 3) m from q_rest (..., 4), rod_rest (...) m
    (trig: q_rest's ``mapping.lean_trig`` where the caller has it)."""
    return rod_rest[..., None] * direction(lean_trig(q_rest) if trig is None else trig)


def balance_frame(q, qd, rod, q_rest, rod_rest, kinematics=None, p_rest=None):
    """(cos α, sin α) (..., 2) of the balance frame (module docstring), scaled by
    |u| / √(|u|² + ε²); q_rest, rod_rest: the standing pose (zero velocity); kinematics:
    ``rod_kinematics(q, qd, rod)`` and p_rest: ``standing_rod(q_rest, rod_rest)`` where the
    caller has them."""
    xp = namespace(q, qd)
    p, v = rod_kinematics(q, qd, rod) if kinematics is None else kinematics
    p0 = standing_rod(q_rest, rod_rest) if p_rest is None else p_rest
    omega = xp.sqrt(G / rod)[..., None]
    u = p[..., :2] + (qd[..., :2] + v[..., :2]) / omega - p0[..., :2]
    norm = xp.sqrt(xp.sum(u * u, axis=-1) + FRAME_EPS**2)
    return u / norm[..., None]


def _turn(vec_xy, frame, inverse: bool):
    """Turn horizontal vectors (..., 2) by the frame's α (back to own axes) or −α."""
    xp = namespace(vec_xy, frame)
    c, s = frame[..., 0], frame[..., 1]
    x, y = vec_xy[..., 0], vec_xy[..., 1]
    if inverse:
        return xp.stack([c * x + s * y, -s * x + c * y], axis=-1)
    return xp.stack([c * x - s * y, s * x + c * y], axis=-1)


def lean_aligned(kinematics, p_rest, frame):
    """The rod kinematics as the network saw them in training, whatever the fall's side.

    Trained on pushes from behind, the network always met the standing lean pointing
    along the fall (the balance frame's x axis); pushed from the front it meets the lean
    on the far side of the fall, which it never saw. This view moves the standing lean
    onto the frame's x axis: the rod's horizontal part becomes ``p − p₀ + |p₀,xy|·ê``
    (ê the frame's direction) with its height from the rod length, and the hip's vertical
    speed follows from the rod constraint (``p·v = 0``). A push from straight behind is
    unchanged (p₀ already lies along ê). Blended in by the frame's size |frame| (0 at
    rest), so it is continuous everywhere. kinematics: ``rod_kinematics`` (p, v)
    (..., 3) each; p_rest: ``standing_rod`` (..., 3); frame: ``balance_frame`` (..., 2).
    Returns (p, v) in the same axes."""
    xp = namespace(frame)
    p, v = kinematics
    size2 = xp.sum(frame * frame, axis=-1)
    w = xp.sqrt(size2)[..., None]
    e = frame / xp.sqrt(size2 + 1e-12)[..., None]
    lean = xp.sqrt(xp.sum(p_rest[..., :2] * p_rest[..., :2], axis=-1))
    moved = p[..., :2] - p_rest[..., :2] + lean[..., None] * e
    length2 = xp.sum(p * p, axis=-1)
    height = xp.sqrt(xp.clip(length2 - xp.sum(moved * moved, axis=-1), 0.01 * length2, None))
    v_z = -xp.sum(moved * v[..., :2], axis=-1) / height
    p_xy = p[..., :2] + w * (moved - p[..., :2])
    p_z = p[..., 2:] + w * (height[..., None] - p[..., 2:])
    vz = v[..., 2:] + w * (v_z[..., None] - v[..., 2:])
    return xp.concat([p_xy, p_z], axis=-1), xp.concat([v[..., :2], vz], axis=-1)


def balance_features(q, qd, rod, mass, frame, stand=None, kinematics=None, p_rest=None):
    """Network inputs (..., 9) of the state q, qd (..., 4), rod (...) in ``frame``; with
    ``stand = (q_rest, rod_rest)`` the rod vector is taken relative to the standing pose's
    (``p − p₀``; ``PhysicsConfig.balance_relative``); kinematics, p_rest: as in
    ``balance_frame``."""
    xp = namespace(q, qd)
    p, v = rod_kinematics(q, qd, rod) if kinematics is None else kinematics
    if stand is not None:
        p = p - (standing_rod(*stand) if p_rest is None else p_rest)
    p_f = _turn(p[..., :2], frame, inverse=True)
    c_f = _turn(qd[..., :2], frame, inverse=True)
    v_f = _turn(v[..., :2], frame, inverse=True)
    return xp.concat(
        [p_f, p[..., 2:], c_f, v_f, v[..., 2:], mass[..., None] + 0 * p[..., :1]], axis=-1
    )


def balance_force(out, frame, q, rod, trig: LeanTrig | None = None):
    """Network outputs (..., 6) in ``frame`` → (generalized force (..., 4) on [x, y, θ, φ]
    in the person's own axes, Δl (...) m): the cart force plus ``Jᵀ F_hip`` at the hip;
    trig: q's ``mapping.lean_trig`` where the caller has it."""
    xp = namespace(out, q)
    f_cart = _turn(out[..., 0:2], frame, inverse=False)
    f_hip_xy = _turn(out[..., 2:4], frame, inverse=False)
    f_hip = xp.concat([f_hip_xy, out[..., 4:5]], axis=-1)
    z = 0 * f_cart[..., 0]
    q_force = push_to_generalized(f_hip, rod, q, trig)
    return q_force + xp.stack([f_cart[..., 0], f_cart[..., 1], z, z], axis=-1), out[..., 5]
