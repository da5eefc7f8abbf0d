"""Frame features and the autoregressive step of skeleton restoration (spec §6), written
once for numpy (runtime) and torch (training, with gradients).

Units: metres, radians; world +z up; 60 Hz, one step = one frame. Arrays carry a leading
batch axis B (people or training windows). Every function accepts numpy arrays or torch
tensors and returns the same kind; torch is never imported here.

Everything a network sees is expressed in the **heading frame** of the current frame t:
origin = (hip x, hip y, cart height h), axes rotated about +z by the facing (yaw) of the
root, where facing = the root's local +x axis projected on the ground. A person anywhere
in a scene, facing any direction, therefore gives the same features as in the data
(people there face +x). Features (dimensions):

* lower frame (110): root rotation relative to the heading (6-D), local 6-D rotations
  of joints 14–21 (48), positions (27) and one-frame displacements (27) of the lower-body
  joints ``[0, 14..21]``, facing change since the previous frame (cos, sin) (2);
* upper frame (156): local 6-D rotations (78), positions (39) and displacements (39) of
  joints 1–13;
* IPM feature of the next frame (15): ``[x, y, θ, φ, e(3), l, Δx, Δy, Δθ, Δφ, Δe(3)]`` —
  cart xy and hip point e relative to the origin, lean angles of the rod direction in the
  heading frame, rod length, and their changes from frame t to t+1.

The decoders predict a change of the part's 6-D rotations (lower: root relative to the
heading + joints 14–21, 54; upper: joints 1–13, 78), which is applied, re-orthonormalised
(Gram–Schmidt) and turned into positions by forward kinematics with the person's own bone
offsets and the hip at the IPM hip point — so bone lengths are exact.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import NamedTuple

from .. import numerics as _det
from ..physics.backend import namespace
from ..physics.mapping import pendulum_to_hip, rod_direction
from ..skeleton import LOWER_BODY, PARENTS

FEATURE_VERSION = 1
LOWER_JOINTS = list(LOWER_BODY)  # [0, 14..21]; rotations predicted for all nine
LEG_JOINTS = LOWER_JOINTS[1:]
UPPER_ROTATED = list(range(1, 14))  # joints 1..13; the root comes from the lower body
LOWER_FRAME_DIM = 6 + 6 * 8 + 3 * 9 + 3 * 9 + 2
UPPER_FRAME_DIM = 6 * 13 + 3 * 13 + 3 * 13
IPM_DIM = 15
LOWER_OUT_DIM = 6 * 9
UPPER_OUT_DIM = 6 * 13
_EPS = 1e-12


def _is_torch(x) -> bool:
    return type(x).__module__.startswith("torch")


def _asin(x):
    return sys.modules["torch"].asin(x) if _is_torch(x) else _det.arcsin(x)


def _atan2(y, x):
    return sys.modules["torch"].atan2(y, x) if _is_torch(x) else _det.arctan2(y, x)


class PoseState(NamedTuple):
    """Pose of B people at one frame, with what the features need from the frame before.

    rotations: (B, 22, 3, 3) local rotations; positions: (B, 22, 3) world joints (m);
    prev_positions: (B, 22, 3) joints one frame earlier (= positions at the first frame);
    prev_heading: (B, 2) facing (cos, sin) one frame earlier; offsets: (B, 22, 3) bone
    offsets (m); cart_height: (B,) cart (ankle midpoint) height h (m).
    """

    rotations: object
    positions: object
    prev_positions: object
    prev_heading: object
    offsets: object
    cart_height: object


class PendulumFrame(NamedTuple):
    """The pendulum of B people at one frame (or, from ``pendulum_frames``, at every frame:
    leading axes (B, T)), with the points the features need, computed once.

    q: (B, 4) ``[x, y, θ, φ]`` (m, rad); rod: (B,) m; hip: (B, 3) the IPM hip point
    ``c + l·d(θ, φ)`` (m, world); direction: (B, 3) the rod direction d(θ, φ).
    """

    q: object
    rod: object
    hip: object
    direction: object


def pendulum_frames(q, rod, cart_height):
    """``PendulumFrame`` of q (..., 4), rod (...) m with cart heights broadcasting to rod's
    shape (m); a whole trajectory (B, T) at once gives the same bits as each frame alone."""
    return PendulumFrame(q, rod, pendulum_to_hip(q, rod, cart_height),
                         rod_direction(q[..., 2], q[..., 3]))  # fmt: skip


class Networks(NamedTuple):
    """The four networks as callables (torch modules or onnxruntime wrappers).

    lower_latent(lower_frame, ipm) -> z; lower_decoder(z, lower_frame) -> delta (B, 54);
    upper_latent(upper_frame, lower_next, ipm) -> z;
    upper_decoder(z, upper_frame, lower_next) -> delta (B, 78).
    """

    lower_latent: Callable
    lower_decoder: Callable
    upper_latent: Callable
    upper_decoder: Callable


def matrix_to_6d(r):
    """(..., 3, 3) -> (..., 6): the first two columns ``[col0, col1]``."""
    xp = namespace(r)
    return xp.concat([r[..., :, 0], r[..., :, 1]], axis=-1)


def sixd_to_matrix(x):
    """(..., 6) -> (..., 3, 3) by Gram–Schmidt (columns b1, b2, b1 × b2)."""
    xp = namespace(x)
    a1, a2 = x[..., 0:3], x[..., 3:6]
    b1 = a1 / xp.sqrt(xp.sum(a1 * a1, axis=-1) + _EPS)[..., None]
    a2 = a2 - xp.sum(b1 * a2, axis=-1)[..., None] * b1
    b2 = a2 / xp.sqrt(xp.sum(a2 * a2, axis=-1) + _EPS)[..., None]
    b3 = xp.stack(
        [
            b1[..., 1] * b2[..., 2] - b1[..., 2] * b2[..., 1],
            b1[..., 2] * b2[..., 0] - b1[..., 0] * b2[..., 2],
            b1[..., 0] * b2[..., 1] - b1[..., 1] * b2[..., 0],
        ],
        axis=-1,
    )
    return xp.stack([b1, b2, b3], axis=-1)


def heading(root_rotation):
    """Facing (cos ψ, sin ψ) of the root's +x axis on the ground: (..., 3, 3) -> (..., 2)."""
    xp = namespace(root_rotation)
    fx, fy = root_rotation[..., 0, 0], root_rotation[..., 1, 0]
    norm = xp.sqrt(fx * fx + fy * fy + _EPS)
    return xp.stack([fx / norm, fy / norm], axis=-1)


def heading_matrix(hd):
    """Rotation about +z by the heading: (..., 2) -> (..., 3, 3)."""
    xp = namespace(hd)
    c, s = hd[..., 0], hd[..., 1]
    zero, one = xp.zeros_like(c), xp.ones_like(c)
    rows = xp.stack([c, -s, zero, s, c, zero, zero, zero, one], -1)
    return rows.reshape(*c.shape, 3, 3)


def to_heading(v, hd):
    """World vectors (..., 3) into the heading frame; hd (..., 2) broadcasts over v[..., 0]."""
    xp = namespace(v)
    c, s = hd[..., 0], hd[..., 1]
    return xp.stack([c * v[..., 0] + s * v[..., 1], c * v[..., 1] - s * v[..., 0], v[..., 2]], -1)


def forward_kinematics(offsets, root_position, rotations, joints=None, positions=None):
    """World joint positions (B, 22, 3) from offsets (B, 22, 3), root position (B, 3) and
    local rotations (B, 22, 3, 3).

    With ``joints`` (non-root joints, parent-closed below the root) only those joints are
    recomputed and the others are copied from ``positions`` (B, 22, 3); with
    ``root_position=None`` the root stays at ``positions[:, 0]``.
    """
    xp = namespace(offsets, rotations)
    todo = set(range(1, len(PARENTS)) if joints is None else joints)
    glob: dict[int, object] = {0: rotations[:, 0]}
    out: list = [None] * len(PARENTS)
    out[0] = positions[:, 0] if root_position is None else root_position + offsets[:, 0]
    for j, parent in enumerate(PARENTS):
        if j == 0:
            continue
        if j not in todo:
            out[j] = positions[:, j]
            continue
        out[j] = out[parent] + (glob[parent] @ offsets[:, j, :, None])[..., 0]
        glob[j] = glob[parent] @ rotations[:, j]
    return xp.stack(out, axis=1)


def _origin(positions, cart_height):
    xp = namespace(positions)
    return xp.stack([positions[:, 0, 0], positions[:, 0, 1], cart_height], axis=-1)


def _part_motion(state, hd, joints):
    """Positions relative to the origin and one-frame displacements, heading frame, flat."""
    b = state.positions.shape[0]
    pos = state.positions[:, joints]
    rel = to_heading(pos - _origin(state.positions, state.cart_height)[:, None], hd[:, None])
    vel = to_heading(pos - state.prev_positions[:, joints], hd[:, None])
    return rel.reshape(b, -1), vel.reshape(b, -1)


def lower_rotations_6d(state, hd=None):
    """The lower body's current rotation vector (B, 54): root relative to the heading,
    then local rotations of joints 14..21 (the quantity the lower decoder changes)."""
    xp = namespace(state.rotations)
    b = state.rotations.shape[0]
    hd = heading(state.rotations[:, 0]) if hd is None else hd
    root = heading_matrix(hd).swapaxes(-1, -2) @ state.rotations[:, 0]
    legs = matrix_to_6d(state.rotations[:, LEG_JOINTS]).reshape(b, -1)
    return xp.concat([matrix_to_6d(root), legs], axis=-1)


def lower_frame(state, hd=None):
    """Lower-body frame features (B, 110) in the heading frame (see the module docstring);
    hd: the state's ``heading`` (B, 2) where the caller has it."""
    xp = namespace(state.rotations)
    hd = heading(state.rotations[:, 0]) if hd is None else hd
    rel, vel = _part_motion(state, hd, LOWER_JOINTS)
    c, s, pc, ps = hd[:, 0], hd[:, 1], state.prev_heading[:, 0], state.prev_heading[:, 1]
    turn = xp.stack([c * pc + s * ps, s * pc - c * ps], axis=-1)
    return xp.concat([lower_rotations_6d(state, hd), rel, vel, turn], axis=-1)


def upper_rotations_6d(state):
    """Local 6-D rotations of joints 1..13, flat (B, 78)."""
    return matrix_to_6d(state.rotations[:, UPPER_ROTATED]).reshape(state.rotations.shape[0], -1)


def upper_frame(state, hd=None):
    """Upper-body frame features (B, 156) in the heading frame (hd: as in ``lower_frame``)."""
    xp = namespace(state.rotations)
    hd = heading(state.rotations[:, 0]) if hd is None else hd
    rel, vel = _part_motion(state, hd, UPPER_ROTATED)
    return xp.concat([upper_rotations_6d(state), rel, vel], axis=-1)


def ipm_features(state, q, rod, q_next, rod_next):
    """IPM feature (B, 15) of the step t -> t+1 in the heading frame of ``state`` (frame t).

    q, q_next: (B, 4) ``[x, y, θ, φ]``; rod, rod_next: (B,) rod lengths (m).
    """
    h = state.cart_height
    now, nxt = pendulum_frames(q, rod, h), pendulum_frames(q_next, rod_next, h)
    return _ipm_features(state, heading(state.rotations[:, 0]), now, nxt)


def _ipm_features(state, hd, now: PendulumFrame, nxt: PendulumFrame):
    """``ipm_features`` from the state's heading hd (B, 2) and the pendulum at frames t and
    t+1 (``PendulumFrame``, (B, ...) each)."""
    xp = namespace(now.q, state.rotations)
    h = state.cart_height
    q, q_next, rod_next = now.q, nxt.q, nxt.rod
    hip, hip_next = now.hip, nxt.hip
    origin = xp.stack([hip[:, 0], hip[:, 1], h], axis=-1)
    zero = xp.zeros_like(h)
    cart = xp.stack([q[:, 0], q[:, 1], zero], axis=-1)
    cart_next = xp.stack([q_next[:, 0], q_next[:, 1], zero], axis=-1)

    def angles(frame):
        d = to_heading(frame.direction, hd)
        return _asin(xp.clip(d[:, 0], -1.0, 1.0)), _atan2(-d[:, 1], d[:, 2])

    theta, phi = angles(now)
    theta_next, phi_next = angles(nxt)
    cart_rel = to_heading(cart_next - xp.stack([origin[:, 0], origin[:, 1], zero], -1), hd)
    parts = [
        cart_rel[:, :2],
        xp.stack([theta_next, phi_next], axis=-1),
        to_heading(hip_next - origin, hd),
        rod_next[:, None],
        to_heading(cart_next - cart, hd)[:, :2],
        xp.stack([theta_next - theta, phi_next - phi], axis=-1),
        to_heading(hip_next - hip, hd),
    ]
    return xp.concat(parts, axis=-1)


def _replace_joints(rotations, joints, new):
    """rotations (B, 22, 3, 3) with ``joints`` replaced by ``new`` (B, len(joints), 3, 3)."""
    xp = namespace(rotations)
    where = {j: k for k, j in enumerate(joints)}
    items = [new[:, where[j]] if j in where else rotations[:, j] for j in range(len(PARENTS))]
    return xp.stack(items, axis=1)


def place_lower(state, root_rotation, leg_rotations, hip_next, hd=None):
    """State after the lower-body step: root (B, 3, 3) world and legs (B, 8, 3, 3) local
    rotations, hip at ``hip_next`` (B, 3). Upper-body rotations and positions are carried
    over unchanged until :func:`place_upper` replaces them. hd: ``state``'s heading (B, 2)
    where the caller has it."""
    xp = namespace(root_rotation)
    new = xp.concat([root_rotation[:, None], leg_rotations], axis=1)
    rotations = _replace_joints(state.rotations, LOWER_JOINTS, new)
    root_position = hip_next - state.offsets[:, 0]
    positions = forward_kinematics(
        state.offsets, root_position, rotations, LEG_JOINTS, state.positions
    )
    return PoseState(
        rotations,
        positions,
        state.positions,
        heading(state.rotations[:, 0]) if hd is None else hd,
        state.offsets,
        state.cart_height,
    )


def apply_lower(state, delta, hip_next, hd=None):
    """Apply a lower-decoder output delta (B, 54) to ``state`` -> state after the lower step
    (hd: as in ``place_lower``)."""
    b = delta.shape[0]
    hd = heading(state.rotations[:, 0]) if hd is None else hd
    mats = sixd_to_matrix((lower_rotations_6d(state, hd) + delta).reshape(b, 9, 6))
    return place_lower(state, heading_matrix(hd) @ mats[:, 0], mats[:, 1:], hip_next, hd)


def place_upper(mid, upper_rotations):
    """Final state of the step: local rotations (B, 13, 3, 3) of joints 1..13 on ``mid``."""
    rotations = _replace_joints(mid.rotations, UPPER_ROTATED, upper_rotations)
    positions = forward_kinematics(mid.offsets, None, rotations, UPPER_ROTATED, mid.positions)
    return mid._replace(rotations=rotations, positions=positions)


def apply_upper(mid, upper_before, delta):
    """Apply an upper-decoder delta (B, 78) to the 6-D rotations ``upper_before`` (B, 78)."""
    b = delta.shape[0]
    return place_upper(mid, sixd_to_matrix((upper_before + delta).reshape(b, 13, 6)))


def restoration_step(state, q, rod, q_next, rod_next, nets: Networks):
    """One frame of restoration t -> t+1 driven by IPM states; returns the new PoseState."""
    h, hd = state.cart_height, heading(state.rotations[:, 0])
    now, nxt = pendulum_frames(q, rod, h), pendulum_frames(q_next, rod_next, h)
    return step_features(state, hd, lower_frame(state, hd), now, nxt, nets)[0]


def step_features(state, hd, low, now: PendulumFrame, nxt: PendulumFrame, nets: Networks):
    """``restoration_step`` from what the step before already computed: the state's heading
    hd (B, 2) and lower frame features low (B, 110), and the pendulum at frames t and t+1
    (``PendulumFrame``). Returns (new PoseState, its heading, its lower frame features):
    the upper step changes neither the root nor the legs, so the lower features of the
    state after the lower step are those of the new state."""
    ipm = _ipm_features(state, hd, now, nxt)
    up = upper_frame(state, hd)
    mid = apply_lower(state, nets.lower_decoder(nets.lower_latent(low, ipm), low), nxt.hip, hd)
    hd_next = heading(mid.rotations[:, 0])
    low_next = lower_frame(mid, hd_next)
    z = nets.upper_latent(up, low_next, ipm)
    new = apply_upper(mid, upper_rotations_6d(state), nets.upper_decoder(z, up, low_next))
    return new, hd_next, low_next


def initial_state(offsets, root_position, rotations, cart_height):
    """Resting state at the first frame (zero velocity): offsets (B, 22, 3), root position
    (B, 3), local rotations (B, 22, 3, 3), cart height (B,)."""
    positions = forward_kinematics(offsets, root_position, rotations)
    return PoseState(
        rotations, positions, positions, heading(rotations[:, 0]), offsets, cart_height
    )
