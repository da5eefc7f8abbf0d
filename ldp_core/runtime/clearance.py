"""Clearance between people's upper bodies in artist scenes (numpy only).

The pendulums keep people's hips and chests apart (``physics.forces.contact``), but the
restored body leans further than its pendulum (a pushed person's head runs 0.17 m ahead of
their hip where the rod leans 0.08 m), so heads and upper torsos of people in a line could
come within 0.12 m of each other. After the body stage, ``clear_upper_bodies`` leans the
upper bodies of people who come too close away from each other:

* per pair of people (hips within ``NEAR_M`` at some frame, at least one of them moving),
  per frame, the **deficit** ``s(t) = max(0, min(c, d(0)) − d(t))`` of the head distance
  (``HEAD_CLEARANCE_M``) and of the distance between the upper torsos (mid-spine → neck
  segments, ``TORSO_CLEARANCE_M``; ×``TORSO_LEVER``, as the neck moves less than the
  head for a lean at the spine's base) — never more than the pair had in the first pose,
  so people standing close keep their own first poses;
* each moving person of the pair takes their share of it (both moving: half each; one
  still: the moving one all), as a horizontal displacement of the head away from the
  other along their hips' direction (the pendulums never let hips pass each other); the
  displacements of all pairs are summed, smoothed in time over ``SMOOTH_S`` (a lean that
  grows and goes smoothly, and starts a little before it is needed; none on the first
  frame, which stays the person's own first pose) and turned into a rotation of the
  spine's base (joint 1) about the horizontal axis across the displacement, by ``|D| / L``
  (L: the head's distance from joint 1), at most ``MAX_LEAN_RAD``: the spine, neck, head
  and arms lean together; hips and legs (so the feet) are untouched;
* ``PASSES`` passes, each on the positions the previous one left.

Every step is continuous in the people's positions (no gate whose flip changes the
outcome). Units: m, s, rad; world +z up; the motions' own frame rate.
"""

from __future__ import annotations

import numpy as np

from ..bvh import Motion
from ..kinematics import forward_kinematics, segment_distances
from ..skeleton import HEAD, HIP, NECK

HEAD_CLEARANCE_M = 0.18
TORSO_CLEARANCE_M = 0.15
TORSO_LEVER = 1.3
NEAR_M = 1.0
SMOOTH_S = 0.2
MAX_LEAN_RAD = 0.35
PASSES = 3
SPINE_BASE, MID_SPINE = 1, 2


#: People per progress report (forward kinematics of 32 people × 600 frames: ~0.1 s).
REPORT_EVERY = 32


def clearance_units(people: int) -> int:
    """Progress units of ``clear_upper_bodies`` on ``people`` people (the most it reports)."""
    return PASSES * (-(-people // REPORT_EVERY) + 1)


def clear_upper_bodies(motions: list[Motion], moving: np.ndarray, progress=None) -> list[Motion]:
    """The ``motions`` (one per person, same frames) with the upper bodies of people who
    come too close leant apart (module docstring); ``moving``: ``(N,)`` bool, whose
    pendulum moves (a still person is never changed). Motions not changed are returned as
    they are. ``progress(done, total)``: called with units of ``clearance_units(N)`` as the
    passes go (an exception it raises stops the step), last with done == total."""
    moving = np.asarray(moving, dtype=bool)
    total = clearance_units(len(motions))
    report = progress if progress is not None else (lambda done, total: None)
    pairs = _candidate_pairs(motions, moving)
    if not pairs:
        report(total, total)
        return list(motions)
    people = sorted({k for pair in pairs for k in pair})
    out = list(motions)
    done = 0
    pos = {}  # a still person's positions never change: computed in the first pass only
    for _ in range(PASSES):
        for a in range(0, len(people), REPORT_EVERY):
            for k in people[a : a + REPORT_EVERY]:
                if moving[k] or k not in pos:
                    pos[k] = forward_kinematics(out[k].offsets, out[k].root_positions,
                                                out[k].rotations)  # fmt: skip
            done += 1
            report(done, total)
        push = {k: np.zeros((out[k].num_frames, 2)) for k in people if moving[k]}
        for i, j in pairs:
            deficit, away = _deficit(pos[i], pos[j])
            share_i = 0.5 if moving[i] and moving[j] else float(moving[i])
            if moving[i]:
                push[i] += (share_i * deficit)[:, None] * away
            if moving[j]:
                push[j] -= ((1.0 - share_i) * deficit)[:, None] * away
        for k, d in push.items():
            if np.any(d):
                out[k] = _lean(out[k], pos[k], _smooth(d, round(SMOOTH_S / out[k].frame_time)))
        done += 1
        report(done, total)
    report(total, total)
    return out


def _candidate_pairs(motions: list[Motion], moving: np.ndarray) -> list[tuple[int, int]]:
    """Pairs (i < j), at least one moving, whose hips' paths come within ``NEAR_M``
    (horizontally, at some common frame). Only the moving people are searched from (a crowd
    of 10,000 with a few pushed costs a few of them), against everybody's path boxes."""
    n = len(motions)
    if n < 2 or not moving.any():
        return []
    hips = [np.asarray(m.root_positions)[:, :2] for m in motions]
    lo = np.array([h.min(axis=0) for h in hips]) - NEAR_M / 2
    hi = np.array([h.max(axis=0) for h in hips]) + NEAR_M / 2
    pairs = set()
    for i in np.flatnonzero(moving):
        overlap = np.all((lo <= hi[i]) & (hi >= lo[i]), axis=1)
        overlap[i] = False
        for j in np.flatnonzero(overlap):
            frames = min(len(hips[i]), len(hips[j]))
            gap = np.linalg.norm(hips[i][:frames] - hips[j][:frames], axis=-1)
            if gap.min() < NEAR_M:
                pairs.add((int(min(i, j)), int(max(i, j))))
    return sorted(pairs)


def _deficit(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(s ``(T,)`` m, unit horizontal direction ``(T, 2)`` from b's hip to a's) of the
    positions ``(T, 22, 3)`` of two people (module docstring)."""
    head = np.linalg.norm(a[:, HEAD] - b[:, HEAD], axis=-1)
    torso = segment_distances(a[:, MID_SPINE], a[:, NECK], b[:, MID_SPINE], b[:, NECK])
    need_head = np.maximum(np.minimum(HEAD_CLEARANCE_M, head[0]) - head, 0.0)
    need_torso = np.maximum(np.minimum(TORSO_CLEARANCE_M, torso[0]) - torso, 0.0)
    deficit = np.maximum(need_head, TORSO_LEVER * need_torso)
    # Apart along the hips' direction: the pendulums keep the hips from passing each other,
    # so it never flips (heads that have come too close may already be side by side).
    apart = a[:, HIP, :2] - b[:, HIP, :2]
    return deficit, apart / np.maximum(np.linalg.norm(apart, axis=-1, keepdims=True), 1e-9)


def _smooth(d: np.ndarray, width: int) -> np.ndarray:
    """Displacements ``(T, 2)`` spread over ±``width`` frames: per frame the largest of
    the neighbours' magnitudes weighted ``1 − smoothstep(|j| / width)``, in the frame's
    own summed direction (a lean reaches its need on time and fades smoothly)."""
    mag = np.linalg.norm(d, axis=-1)
    out = mag.copy()
    for j in range(1, width + 1):
        x = j / (width + 1)
        k = 1.0 - x * x * (3.0 - 2.0 * x)
        np.maximum(out[j:], mag[:-j] * k, out=out[j:])
        np.maximum(out[:-j], mag[j:] * k, out=out[:-j])
    # The direction: the displacements summed over the same window (continuous).
    csum = np.concatenate([np.zeros((1, 2)), np.cumsum(d, axis=0)])
    t = np.arange(len(d))
    lo, hi = np.maximum(t - width, 0), np.minimum(t + width + 1, len(d))
    direction = csum[hi] - csum[lo]
    norm = np.linalg.norm(direction, axis=-1, keepdims=True)
    # Nothing on the first frame (the person's own first pose), growing in over the window.
    x = np.clip(t / (width + 1), 0.0, 1.0)
    out = out * (x * x * (3.0 - 2.0 * x))
    return np.where(norm > 1e-12, direction / np.maximum(norm, 1e-12), 0.0) * out[:, None]


def _lean(motion: Motion, pos: np.ndarray, d: np.ndarray) -> Motion:
    """``motion`` with its spine's base turned so that the head moves by the horizontal
    displacements ``d`` ``(T, 2)`` m (module docstring); ``pos``: its positions."""
    lever = float(np.linalg.norm(pos[0, HEAD] - pos[0, SPINE_BASE]))
    mag = np.linalg.norm(d, axis=-1)
    angle = np.minimum(mag / max(lever, 0.1), MAX_LEAN_RAD)
    unit = np.zeros((len(d), 3))
    unit[:, :2] = d / np.maximum(mag, 1e-12)[:, None]
    axis = np.cross(np.array([0.0, 0.0, 1.0]), unit)  # z × u: the head moves along +u
    lean = angle > 0.0  # frames without a lean keep their rotations bit for bit
    turn = _axis_angle(axis[lean], angle[lean])  # (L, 3, 3) world
    rot = np.array(motion.rotations)
    root, base = rot[lean, HIP], rot[lean, SPINE_BASE]
    # world turn about the spine's base: local' = R_rootᵀ · turn · R_root · local
    rot[lean, SPINE_BASE] = np.einsum("tji,tjk,tkl,tlm->tim", root, turn, root, base)
    return Motion(motion.offsets, motion.root_positions, rot, frame_time=motion.frame_time)


def _axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(T, 3, 3)`` about unit ``axis`` ``(T, 3)`` by ``angle`` ``(T,)``
    rad (Rodrigues; a zero axis gives the identity)."""
    x, y, z = axis[:, 0], axis[:, 1], axis[:, 2]
    zero = np.zeros_like(x)
    k = np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1),
                  np.stack([-y, x, zero], -1)], -2)  # fmt: skip
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3)[None] + s * k + (1.0 - c) * (k @ k)
