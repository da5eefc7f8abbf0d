"""Forces without learned parameters (spec §5), generalized 4-vectors on ``[x, y, θ, φ]``.

Shapes: one person's state ``q, qd`` is (..., 4); a group is (N, 4) or (B, N, 4).
Units: N on x, y; N·m on θ, φ. Works on numpy arrays and torch tensors.
"""

from __future__ import annotations

import numpy as np

from . import constants as K
from .backend import namespace
from .dynamics import gravity
from .mapping import LeanTrig, lean_trig


def pd_balance(s, s_prev, target, l, mass, kp=K.KP, kd=K.KD):
    """PD balance recovery towards ``target`` with gravity compensation.

    ``s = [ẋ, ẏ, θ, φ]`` now and one step before (..., 4); ``target`` (..., 4), the
    standing state (``[0, 0, θ₀, φ₀]``: people lean ≈ +0.05 rad when standing).
    ``F = K_p e + K_d (e_t − e_{t−1}) + G(target)`` with ``e = target − s``; the
    difference is per step (not divided by dt), as the paper's gains assume. The
    gravity term makes the target an equilibrium, so an unpushed person stays still.
    """
    xp = namespace(s, target)
    kp = xp.asarray(kp, like=s)
    kd = xp.asarray(kd, like=s)
    e = target - s
    de = s_prev - s
    t = xp.stack([xp.zeros_like(target[..., 0])] * 2 + [target[..., 2], target[..., 3]], axis=-1)
    return kp * e + kd * de + gravity(t, l, mass)


def friction(qd, mu):
    """Ground friction ``−μ [ẋ, ẏ, 0, 0]`` (μ in N·s/m): qd (..., 4) → (..., 4)."""
    xp = namespace(qd)
    z = xp.zeros_like(qd[..., 0])
    return xp.stack([-mu * qd[..., 0], -mu * qd[..., 1], z, z], axis=-1)


def push_to_generalized(force, distance, q, trig: LeanTrig | None = None):
    """Cartesian push ``F`` (..., 3) N at ``distance`` (...) m up the rod → ``Q = Jᵀ F`` (..., 4).

    ``J = ∂p/∂q`` for ``p = c + s·d(θ, φ)``; trig: q's ``mapping.lean_trig`` where the
    caller has it.
    """
    xp = namespace(force, q)
    st, ct, sp, cp = lean_trig(q) if trig is None else trig
    fx, fy, fz = force[..., 0], force[..., 1], force[..., 2]
    s = distance
    return xp.stack(
        [
            fx + 0 * s,
            fy + 0 * s,
            s * (fx * ct + fy * st * sp - fz * st * cp),
            -s * (fy * ct * cp + fz * ct * sp),
        ],
        axis=-1,
    )


def pairwise(a):
    """Differences ``a_n − a_j`` for every ordered pair: (..., N, k) → (..., N, N, k)."""
    return a[..., :, None, :] - a[..., None, :, :]


def neighbours(q, radius=K.NEIGHBOUR_RADIUS):
    """Neighbour mask (..., N, N): cart distance < radius, self excluded."""
    xp = namespace(q)
    r = pairwise(q[..., :2])
    dist = xp.sqrt(xp.sum(r * r, axis=-1))
    n = q.shape[-2]
    eye = xp.asarray([[i == j for j in range(n)] for i in range(n)], like=dist) > 0.5
    return (dist < radius) & ~eye


def repulsion(q, qd, mask, dt, u=K.REPULSION_U, sigma=K.REPULSION_SIGMA, gated=True):
    """Analytic xy repulsion on each person from its neighbours, summed: (..., N, 4).

    ``F = −∇_r U(b)``, ``U = u·exp(−b/σ)``, ``b = ½√((|r| + |r − w|)² − |w|²)``,
    ``r = r_n − r_j``, ``w = dt·(ṙ_j − ṙ_n)``. With ``gated`` (default) it acts only
    when the neighbour's cart moves faster than 0.1 m/s and is scaled by
    ``clamp(|ṙ_j − ṙ_n|, 0.8, 10) · min(1, 0.5 + (0.5 − |r|)·0.5/0.4)``, as in the
    original code: ungated, people standing 0.2–0.45 m apart repel each other.
    """
    q_n, qd_n, q_j, qd_j = pair_states(q, qd)
    return repulsion_pairs(q_n, qd_n, q_j, qd_j, mask, dt, u, sigma, gated)


def pair_states(q, qd):
    """Both ends of every ordered pair (n, j) in one frame: (q_n, qd_n) (..., N, 1, 4) and
    (q_j, qd_j) (..., 1, N, 4), broadcasting to (..., N, N, 4)."""
    return q[..., :, None, :], qd[..., :, None, :], q[..., None, :, :], qd[..., None, :, :]


def repulsion_pairs(
    q_n,
    qd_n,
    q_j,
    qd_j,
    mask,
    dt,
    u=K.REPULSION_U,
    sigma=K.REPULSION_SIGMA,
    gated=True,
    symmetric=False,
):
    """``repulsion`` on pair states (see ``pair_states``); mask (..., N, N) → (..., N, 4).

    ``symmetric``: act only while the two approach each other faster than 0.1 m/s
    (``(ṙ_j − ṙ_n)·r̂ > 0.1``) instead of while the neighbour moves, so that the pair
    forces are equal and opposite (momentum is conserved: a push travelling down a line
    does not grow) and people moving apart are not pushed further (a dense line does not
    burst apart). Tried and rejected (docs/SCENES.md): any relative speed > 0.1 m/s (the
    line bursts, nobody rests within 6 s) and a smooth ramp (people creep)."""
    xp = namespace(q_n, qd_n)
    eps = 1e-9
    r = q_n[..., :2] - q_j[..., :2]
    rel_vel = qd_j[..., :2] - qd_n[..., :2]  # ṙ_j − ṙ_n
    w = dt * rel_vel
    rn = xp.sqrt(xp.sum(r * r, axis=-1) + eps)
    rw = r - w
    rwn = xp.sqrt(xp.sum(rw * rw, axis=-1) + eps)
    wn2 = xp.sum(w * w, axis=-1)
    b = 0.5 * xp.sqrt(xp.clip((rn + rwn) ** 2 - wn2, eps, None))
    grad_b = ((rn + rwn) / (4 * b))[..., None] * (r / rn[..., None] + rw / rwn[..., None])
    f = (u / sigma) * xp.exp(-b / sigma)[..., None] * grad_b  # (..., N, N, 2)
    weight = mask * 1.0
    if gated:
        speed_j = xp.sqrt(xp.sum(qd_j[..., :2] ** 2, axis=-1) + eps)  # (..., 1|N, N)
        rel_speed = xp.sqrt(xp.sum(rel_vel * rel_vel, axis=-1) + eps)
        scale = xp.clip(rel_speed, 0.8, 10.0) * xp.clip(0.5 + (0.5 - rn) * 0.5 / 0.4, None, 1.0)
        if symmetric:
            approach = xp.sum(rel_vel * r, axis=-1) / rn  # > 0: j comes towards n
            moving = approach > 0.1
        else:
            moving = speed_j > 0.1
        weight = weight * moving * scale
    fxy = xp.sum(weight[..., None] * f, axis=-2)
    z = xp.zeros_like(fxy[..., 0])
    return xp.stack([fxy[..., 0], fxy[..., 1], z, z], axis=-1)


def _labels(angle, positive_label):
    xp = namespace(angle)
    small = xp.abs(angle) < K.LABEL_THRESHOLD
    pos = angle > 0 if positive_label == 1 else angle < 0
    zero = xp.zeros_like(angle)  # not 0·angle: a NaN angle must still give a valid label
    return xp.where(small, zero, xp.where(pos, zero + 1, zero + 2))


def _table_lookup(table, label_n, label_j, fore):
    """Signs of a 3×3×2 table per pair: integer indexing on numpy, one-hot weights on torch
    (which keeps the graph free of integer indexing); both give the same exact ±1/0."""
    if namespace(label_n, label_j).name == "numpy":
        signs = np.asarray(table, dtype=np.float64)
        return signs[label_n.astype(np.intp), label_j.astype(np.intp), (~fore).astype(np.intp)]
    out = 0 * label_n * label_j
    for a in range(3):
        for b in range(3):
            for loc in range(2):
                sign = table[a][b][loc]
                if sign:
                    hit = (label_n == a) & (label_j == b) & (fore if loc == 0 else ~fore)
                    out = out + sign * hit
    return out


def interaction_torques(q, mask, k_theta=K.K_THETA, k_phi=K.K_PHI):
    """Constant-magnitude θ/φ torques from the sign tables, summed over neighbours: (..., N, 4)."""
    q_n, _, q_j, _ = pair_states(q, q)
    return interaction_torques_pairs(q_n, q_j, mask, k_theta, k_phi)


def interaction_torques_pairs(q_n, q_j, mask, k_theta=K.K_THETA, k_phi=K.K_PHI):
    """``interaction_torques`` on pair states in the frame of n: 'fore' means x_j > x_n (θ)
    and y_j > y_n (φ) in that frame. mask (..., N, N) → (..., N, 4)."""
    xp = namespace(q_n, q_j)
    th_n, th_j = _labels(q_n[..., 2], 1), _labels(q_j[..., 2], 1)
    ph_n, ph_j = _labels(q_n[..., 3], 2), _labels(q_j[..., 3], 2)
    fore_x = q_j[..., 0] > q_n[..., 0]
    fore_y = q_j[..., 1] > q_n[..., 1]
    signs = xp.stack(
        [
            _table_lookup(K.THETA_SIGNS, th_n, th_j, fore_x),
            _table_lookup(K.PHI_SIGNS, ph_n, ph_j, fore_y),
        ],
        axis=-1,
    )
    # Summed over j along a non-last axis: numpy then adds the pairs one after the other
    # in j order, so padded neighbour lists (``neighbours``) give the same bits as the
    # dense N × N sum, whatever their width (a last-axis sum would be pairwise).
    tau = xp.sum(mask[..., None] * signs, axis=-2)
    tau_t, tau_p = k_theta * tau[..., 0], k_phi * tau[..., 1]
    z = xp.zeros_like(tau_t)
    return xp.stack([z, z, tau_t, tau_p], axis=-1)


def interaction_features(q, qd):
    """The 10 interaction-MLP inputs for every ordered pair (n, j): (..., N, N, 10), raw units.

    Order ``[x_nj, y_nj, ẋ_nj, ẏ_nj, θ_n, θ_j, φ_n, φ_j, θ̇_nj, φ̇_nj]``, ``a_nj = a_n − a_j``.
    """
    return interaction_features_pairs(*pair_states(q, qd))


def interaction_features_pairs(q_n, qd_n, q_j, qd_j):
    """``interaction_features`` on pair states (see ``pair_states``): (..., N, N, 10)."""
    xp = namespace(q_n, qd_n)
    dq, dqd = q_n - q_j, qd_n - qd_j
    full = 0 * dq[..., 0]
    return xp.stack(
        [
            dq[..., 0],
            dq[..., 1],
            dqd[..., 0],
            dqd[..., 1],
            q_n[..., 2] + full,
            q_j[..., 2] + full,
            q_n[..., 3] + full,
            q_j[..., 3] + full,
            dqd[..., 2],
            dqd[..., 3],
        ],
        axis=-1,
    )


def contact(
    q_n,
    qd_n,
    rod_n,
    q_j,
    qd_j,
    rod_j,
    mask,
    gate,
    reach=K.CONTACT_DISTANCE,
    stiffness=K.CONTACT_STIFFNESS,
    damping=K.CONTACT_DAMPING,
    tangential=K.CONTACT_TANGENTIAL_DAMPING,
    ramp=K.CONTACT_RAMP,
    offsets=K.CONTACT_OFFSETS,
    trig_n: LeanTrig | None = None,
):
    """Body contact between every pair, in the frame of n, at the hips (the point masses)
    and at points ``offsets`` m further up the rods (the chest), so that leaning bodies do
    not pass through each other either.

    A spring-damper per contact point on the horizontal distance d of the two people's
    points below ``reach`` (m): ``F = (k·δ + c·min(1, δ / ramp)·max(0, −ḋ))·û`` at the point,
    δ = reach − d > 0, û from j to n, ḋ the points' closing speed, plus friction between the
    bodies ``−c_t·min(1, δ / ramp)·v_⊥`` on the points' relative sliding velocity v_⊥
    (across û; ``tangential`` = c_t N·s/m), all times ``gate`` (the
    relative-speed gate: people at rest never push each other). Continuous in positions and
    speeds. Returned as generalized force ``Σ Jᵀ F`` (..., N, 4). Cart heights are taken
    equal (people on one floor); rods (..., N, 1) / (..., 1, N); trig_n: q_n's
    ``mapping.lean_trig`` where the caller has it ((..., N, 1) each).
    """
    xp = namespace(q_n, qd_n)
    from .self_frame import rod_kinematics

    q = q_n[..., 0, :]
    total = 0 * q
    trig_n = lean_trig(q_n) if trig_n is None else trig_n
    trig = LeanTrig(*(x[..., 0] for x in trig_n))
    unit_n, rate_n = rod_kinematics(q_n, qd_n, 0 * rod_n + 1.0, trig_n)
    unit_j, rate_j = rod_kinematics(q_j, qd_j, 0 * rod_j + 1.0)
    for offset in offsets:
        s_n, s_j = rod_n + offset, rod_j + offset
        r = q_n[..., :2] + s_n[..., None] * unit_n[..., :2]
        r = r - q_j[..., :2] - s_j[..., None] * unit_j[..., :2]
        v = qd_n[..., :2] + s_n[..., None] * rate_n[..., :2]
        v = v - qd_j[..., :2] - s_j[..., None] * rate_j[..., :2]
        d = xp.sqrt(xp.sum(r * r, axis=-1) + 1e-12)
        u_hat = r / d[..., None]
        closing = xp.sum(v * u_hat, axis=-1)  # ḋ
        depth = xp.clip(reach - d, 0.0, None)
        engaged = xp.clip(depth / ramp, None, 1.0)
        magnitude = stiffness * depth + damping * engaged * xp.clip(-closing, 0.0, None)
        # Friction between the bodies: a damper on the points' relative sliding (the
        # velocity across û), as deep in as the normal damping.
        sliding = v - closing[..., None] * u_hat
        normal = (mask * gate * magnitude)[..., None] * u_hat
        drag = (mask * gate * tangential * engaged)[..., None] * sliding
        f = xp.sum(normal - drag, axis=-2)  # (..., N, 2)
        z = xp.zeros_like(f[..., 0])
        force = xp.stack([f[..., 0], f[..., 1], z], axis=-1)
        total = total + push_to_generalized(force, rod_n[..., 0] + offset, q, trig)
    return total
