"""Foot-contact cleanup of restored motions (pure numpy post-process).

The restoration networks move the feet a little on every frame, so a foot that should stand
still slides (foot skating, spec §7 FSE). ``clean_foot_contacts`` finds the frames where a
foot is on the ground and nearly still, holds the toe and the ankle where they were at the
onset of that contact, and reaches them by analytic two-bone IK of the leg (hip 14/18 →
knee 15/19 → ankle 16/20), then turns the ankle so that the toe (17/21) lands on its
planted position too. Only the *local rotations* of the leg joints 14–16 / 18–20 change:
the root (position and rotation) stays where the IPM put it, the upper body and bone
lengths are untouched (positions are still forward kinematics of the person's offsets).

Contact detection, per foot, on the toe: a frame is *strictly* in contact when the toe is
lower than ``enter_height`` and its horizontal speed is below ``enter_speed``; it is
*loosely* in contact below ``exit_height`` / ``exit_speed``. A contact is a run of loose
frames that holds at least one strict frame (hysteresis) and lasts at least
``min_frames``. The correction is blended in over ``blend_frames`` frames before the
onset and out over ``blend_frames`` frames after the end (smoothstep weights), so the foot
does not pop, and lifted on the way (``lift_blends``), so it does not slide. A planted foot
whose restored foot has moved ``replant_distance`` away is re-planted: a quick step of
``step_frames`` frames through the air (lifted ``step_height``) to where the restored foot
is — the pushed body's restored feet follow the hip, the recorded people step. A toe
under the floor (z < 0) is in contact whatever its speed, and a foot planted under the
floor stands on it (``floor_contacts``). Frame 0 is never changed. Units: metres in,
heights in cm and speeds in cm per frame in the settings (as the FSE metric).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..bvh import Motion
from ..kinematics import forward_kinematics, global_rotations
from ..skeleton import HIP

#: (hip, knee, ankle, toe) joint indices of the right and the left leg.
LEGS: tuple[tuple[int, int, int, int], ...] = ((14, 15, 16, 17), (18, 19, 20, 21))
CM_PER_M = 100.0
_EPS = 1e-9


@dataclass(frozen=True)
class FootContactConfig:
    """Thresholds of the contact detection and the IK (chosen on validation trials)."""

    enter_height: float = 2.5  # cm, toe height for a strict contact frame
    enter_speed: float = 1.0  # cm/frame, horizontal toe speed for a strict contact frame
    exit_height: float = 3.0  # cm, loose contact (hysteresis): the contact ends when the
    exit_speed: float = float("inf")  # toe rises above 3 cm, whatever its speed
    min_frames: int = 3  # shortest contact kept
    blend_frames: int = 4  # frames of blending in before and out after a contact
    rotate_ankle: bool = True  # also turn the ankle so the toe stays on its planted spot
    max_reach: float = 0.999  # fraction of thigh + shin length the IK may stretch to
    anchor: str = "onset"  # planted spot: "onset" (the contact's first frame) or "mean"
    #: Re-planting (a quick step): a planted foot is lifted and set down again where the
    #: restored foot is once that has moved more than ``replant_distance`` cm (horizontally)
    #: from where it was planted; inf = never (hold it for the whole contact).
    replant_distance: float = 10.0
    step_frames: int = 16  # frames of the step in the air between two planted spots
    step_height: float = 5.0  # cm, toe and ankle lift at the middle of the step
    #: 0: the foot rises and falls on a sin(π·u) bell while it moves across on a smoothstep
    #: (u: the step's phase). > 0: it rises to ``step_height`` over this fraction of the
    #: step (and comes down over the last), moving across only while it is at least half
    #: that high, so a long step does not brush the floor on its way (FSE).
    step_rise: float = 0.0
    #: Lift the foot by up to ``step_height`` while it blends between its planted spot and
    #: the restored foot (before and after a contact), so it does not slide on the ground.
    lift_blends: bool = False
    #: A toe below the floor (z < 0) is in contact whatever its speed, and a planted spot
    #: below the floor is raised onto it (restored feet can sink and slide under it).
    floor_contacts: bool = True
    #: One foot in the air at a time: a re-plant that would start while the other foot is
    #: off the ground (its own re-plant, or a swing of the restored foot outside its
    #: contacts), or less than ``double_support_frames`` before or after, waits until it can
    #: (the planted foot holds meanwhile); a step that cannot land within its contact is not
    #: taken. Off: each leg's re-plants are placed on their own.
    exclusive_steps: bool = False
    double_support_frames: int = 2
    #: A re-plant starts this many frames before the restored ankle is ``replant_distance``
    #: away (the motion is known ahead), so a long step lands where the foot is going
    #: instead of trailing it; never before ``min_frames`` frames of the planted segment.
    lead_frames: int = 10
    #: Swing clearance (cm; 0 = off): outside contacts, blends and re-plants, a restored toe
    #: lower than this is lifted (ankle and toe together) to this height, fading in and out
    #: over ``clearance_ramp`` frames from the nearest held frame — a swinging foot that
    #: brushes the floor skates (FSE) although it is not standing.
    swing_clearance: float = 3.0
    clearance_ramp: int = 3


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open [start, stop) runs of True in a 1-D boolean array."""
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def detect_contacts(toe: np.ndarray, cfg: FootContactConfig) -> list[tuple[int, int]]:
    """Contact intervals [start, stop) of one toe trajectory ``(T, 3)`` m (see module doc)."""
    toe_cm = np.asarray(toe, dtype=np.float64) * CM_PER_M
    speed = np.zeros(len(toe_cm))
    if len(toe_cm) > 1:
        speed[1:] = np.linalg.norm(np.diff(toe_cm[:, :2], axis=0), axis=-1)
        speed[0] = speed[1]
    height = toe_cm[:, 2]
    strict = (height < cfg.enter_height) & (speed < cfg.enter_speed)
    if cfg.floor_contacts:
        strict |= height < 0.0
    loose = (height < cfg.exit_height) & (speed < cfg.exit_speed)
    return [
        (a, b) for a, b in _runs(loose | strict) if b - a >= cfg.min_frames and strict[a:b].any()
    ]


def contact_weights(
    contacts: list[tuple[int, int]], frames: int, blend: int
) -> tuple[np.ndarray, np.ndarray]:
    """Blend weight ``(T,)`` in [0, 1] and anchor frame ``(T,)`` (the contact's onset) per
    frame; weight 1 inside a contact, smoothstep ramps of ``blend`` frames on both sides."""
    weight = np.zeros(frames)
    anchor = np.zeros(frames, dtype=np.int64)
    t = np.arange(frames)
    for start, stop in contacts:
        dist = np.maximum(np.maximum(start - t, t - (stop - 1)), 0)  # frames outside
        x = np.clip(1.0 - dist / (blend + 1), 0.0, 1.0)
        w = x * x * (3.0 - 2.0 * x)
        better = w > weight
        weight[better] = w[better]
        anchor[better] = start
    weight[0] = 0.0  # frame 0 is the given frame
    return weight, anchor


def replant_due(ankle: np.ndarray, s: int, stop: int, cfg: FootContactConfig) -> int | None:
    """The frame a foot planted at ``s`` (contact ending at ``stop``) lifts off for a
    re-plant: ``cfg.lead_frames`` before the restored ankle (``(T, 3)`` m) is first more
    than ``cfg.replant_distance`` cm (horizontally) from where it was at ``s``, never before
    ``cfg.min_frames`` frames of the planted segment; None when it never gets that far."""
    drift = np.linalg.norm(ankle[s + 1 : stop, :2] - ankle[s, :2], axis=-1)
    hit = np.flatnonzero(drift > cfg.replant_distance / CM_PER_M)
    if hit.size == 0:
        return None
    return max(s + 1 + int(hit[0]) - cfg.lead_frames, s + cfg.min_frames)


def split_contacts(
    contacts: list[tuple[int, int]], ankle: np.ndarray, cfg: FootContactConfig
) -> tuple[list[tuple[int, int]], list[tuple[int, int, int]]]:
    """Re-planting: split each contact where the restored ankle (``(T, 3)`` m) has moved
    more than ``cfg.replant_distance`` cm horizontally from the ankle at the segment's
    onset. Returns the planted segments ``[start, stop)`` and the steps between consecutive
    segments as ``(start_k, stop_k, start_k+1)``: the step leaves the spot planted at
    ``start_k`` on frame ``stop_k`` and lands on frame ``start_k+1``
    (``cfg.step_frames`` later); no step starts without ``cfg.min_frames`` frames left to
    land on."""
    if not np.isfinite(cfg.replant_distance):
        return list(contacts), []
    segments, steps = [], []
    for start, stop in contacts:
        s = start
        while True:
            end = replant_due(ankle, s, stop, cfg)
            if end is None:
                segments.append((s, stop))
                break
            nxt = end + cfg.step_frames
            if stop - nxt < cfg.min_frames:  # no room to land: stay planted to the end
                segments.append((s, stop))
                break
            segments.append((s, end))
            steps.append((s, end, nxt))
            s = nxt
    return segments, steps


def split_contacts_exclusive(
    contacts: list[list[tuple[int, int]]], ankles: list[np.ndarray], frames: int,
    cfg: FootContactConfig,
) -> list[tuple[list[tuple[int, int]], list[tuple[int, int, int]]]]:  # fmt: skip
    """``split_contacts`` of both legs at once with ``cfg.exclusive_steps``: re-plants in
    the order of the frames where they are due, each one moved later (never earlier) until
    the other leg is on the ground from ``double_support_frames`` before its lift-off to as
    long after its landing. Returns ``(segments, steps)`` per leg as ``split_contacts``."""
    gap = max(int(cfg.double_support_frames), 0)
    air = []  # per leg: frames the foot is off the ground (outside contacts, then steps)
    for legs_contacts in contacts:
        a = np.ones(frames, dtype=bool)
        for start, stop in legs_contacts:
            a[start:stop] = False
        air.append(a)
    out = [([], []) for _ in contacts]
    # per leg: (contact index, segment start) of the segment being split; None = done
    cursor: list[tuple[int, int] | None] = [
        (0, legs_contacts[0][0]) if legs_contacts else None for legs_contacts in contacts
    ]

    def close_segment(leg: int, stop: int) -> None:
        k, s = cursor[leg]
        out[leg][0].append((s, stop))
        k += 1
        cursor[leg] = (k, contacts[leg][k][0]) if k < len(contacts[leg]) else None

    while any(c is not None for c in cursor):
        pending = []
        for leg, c in enumerate(cursor):
            if c is None:
                continue
            k, s = c
            end = None
            if np.isfinite(cfg.replant_distance):
                end = replant_due(ankles[leg], s, contacts[leg][k][1], cfg)
            if end is None:
                close_segment(leg, contacts[leg][c[0]][1])
                continue
            pending.append((end, leg))
        if not pending:
            continue
        end, leg = min(pending)
        k, s = cursor[leg]
        stop = contacts[leg][k][1]
        others = [a for i, a in enumerate(air) if i != leg]
        start = None
        for f in range(end, stop - cfg.step_frames - cfg.min_frames + 1):
            lo, hi = max(f - gap, 0), min(f + cfg.step_frames + gap, frames)
            if not any(a[lo:hi].any() for a in others):
                start = f
                break
        if start is None:  # no room to step and land: stay planted to the contact's end
            close_segment(leg, stop)
            continue
        nxt = start + cfg.step_frames
        out[leg][0].append((s, start))
        out[leg][1].append((s, start, nxt))
        air[leg][start:nxt] = True
        cursor[leg] = (k, nxt)
    return out


def _within_reach(goal: np.ndarray, hip: np.ndarray, reach: float) -> np.ndarray:
    """Foot goals ``(F, 2, 3)`` (ankle, toe) moved horizontally towards the hip ``(F, 3)``
    where the ankle is out of the leg's ``reach`` (m), keeping their heights: a lifted
    foot stays lifted (the IK alone would pull it down along the hip–ankle line)."""
    ankle = goal[:, 0]
    dz = ankle[:, 2] - hip[:, 2]
    flat = ankle[:, :2] - hip[:, :2]
    dist = np.linalg.norm(flat, axis=-1)
    room = np.sqrt(np.maximum(reach**2 - dz**2, 0.0))
    far = np.hypot(dist, dz) > reach
    if not np.any(far):
        return goal
    scale = np.where(far, room / np.maximum(dist, _EPS), 1.0)
    shift = flat * (scale - 1.0)[:, None]
    out = goal.copy()
    out[:, :, :2] += shift[:, None, :]
    return out


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(norm, _EPS), norm[..., 0]


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Shortest-arc rotations ``(..., 3, 3)`` turning direction ``a`` into ``b`` (``(..., 3)``)."""
    a, _ = _unit(a)
    b, _ = _unit(b)
    v = np.cross(a, b)
    c = np.sum(a * b, axis=-1)
    k = np.zeros(a.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    k[..., 1, 0], k[..., 2, 0], k[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    eye = np.broadcast_to(np.eye(3), k.shape)
    rot = eye + k + (k @ k) / np.maximum(1.0 + c, _EPS)[..., None, None]
    # Opposite directions: half turn about an axis perpendicular to a.
    opposite = c < -1.0 + 1e-9
    if np.any(opposite):
        ao = a[opposite]
        axis = np.cross(ao, np.where(np.abs(ao[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
        axis, _ = _unit(axis)
        rot[opposite] = 2.0 * axis[:, :, None] * axis[:, None, :] - np.eye(3)
    return rot


def two_bone_ik(
    hip: np.ndarray,
    knee: np.ndarray,
    target: np.ndarray,
    thigh: float,
    shin: float,
    facing: np.ndarray,
    max_reach: float = 0.999,
) -> tuple[np.ndarray, np.ndarray]:
    """New knee and ankle positions ``(F, 3)`` for an ankle ``target`` ``(F, 3)``.

    The knee stays in the plane of the hip, the target and the current knee (pole = the
    current knee); where that plane is degenerate the knee bends towards ``facing``. The
    hip–ankle distance is clamped to what the bones can reach.
    """
    u, dist = _unit(target - hip)
    dist = np.clip(dist, abs(thigh - shin) + 1e-6, max_reach * (thigh + shin))
    pole = knee - hip
    pole = pole - np.sum(pole * u, axis=-1, keepdims=True) * u
    fallback = facing - np.sum(facing * u, axis=-1, keepdims=True) * u
    small = np.linalg.norm(pole, axis=-1) < 1e-6
    pole = np.where(small[:, None], fallback, pole)
    n, _ = _unit(pole)
    cos_a = np.clip((thigh**2 + dist**2 - shin**2) / (2.0 * thigh * dist), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a**2)
    new_knee = hip + thigh * (cos_a[:, None] * u + sin_a[:, None] * n)
    new_ankle = hip + dist[:, None] * u
    return new_knee, new_ankle


def solve_leg(
    rot: np.ndarray,
    pos: np.ndarray,
    glob: np.ndarray,
    leg: tuple[int, int, int, int],
    idx: np.ndarray,
    ankle_target: np.ndarray,
    toe_target: np.ndarray,
    pole: np.ndarray,
    thigh: float,
    shin: float,
    max_reach: float = 0.999,
    rotate_ankle: bool = True,
) -> None:
    """Turn one leg so that its ankle reaches ``ankle_target`` and its toe points at
    ``toe_target`` (``(F, 3)`` m) on frames ``idx`` (``(F,)``): analytic two-bone IK with
    the knee in the plane of the hip, the target and ``pole`` (``(F, 3)``, a point the knee
    bends towards), then shortest-arc turns of the thigh, the shin and the foot. Writes the
    local rotations of the leg's hip, knee and ankle into ``rot`` (``(T, 22, 3, 3)``) in
    place; ``pos`` (``(T, 22, 3)``) and ``glob`` (``(T, 22, 3, 3)``) are the motion's
    positions and global rotations before the change (read only). Bone lengths stay exact.
    """
    hip_j, knee_j, ankle_j, toe_j = leg
    p = pos[idx]
    hip, knee, ankle, toe = p[:, hip_j], p[:, knee_j], p[:, ankle_j], p[:, toe_j]
    facing = glob[idx, HIP, :, 0]
    new_knee, new_ankle = two_bone_ik(hip, pole, ankle_target, thigh, shin, facing, max_reach)
    g = glob[idx]
    r1 = rotation_between(knee - hip, new_knee - hip)
    g_hip = r1 @ g[:, hip_j]
    shin_dir = (r1 @ (ankle - knee)[..., None])[..., 0]
    r2 = rotation_between(shin_dir, new_ankle - new_knee)
    g_knee = r2 @ r1 @ g[:, knee_j]
    g_ankle = r2 @ r1 @ g[:, ankle_j]
    if rotate_ankle:
        foot_dir = (r2 @ r1 @ (toe - ankle)[..., None])[..., 0]
        g_ankle = rotation_between(foot_dir, toe_target - new_ankle) @ g_ankle
    parent = g[:, HIP]
    rot[idx, hip_j] = np.swapaxes(parent, -1, -2) @ g_hip
    rot[idx, knee_j] = np.swapaxes(g_hip, -1, -2) @ g_knee
    rot[idx, ankle_j] = np.swapaxes(g_knee, -1, -2) @ g_ankle


def _lift_swings(goal: np.ndarray, weight: np.ndarray, foot: np.ndarray,
                 cfg: FootContactConfig) -> None:  # fmt: skip
    """Swing clearance (``cfg.swing_clearance``), in place: on the free frames (weight 0,
    never frame 0) the goal (``(T, 2, 3)``, ankle and toe) becomes the restored foot
    ``foot`` (``(T, 2, 3)`` m) raised by ``max(0, clearance − toe height)``, times a
    smoothstep of the frames to the nearest held frame over ``cfg.clearance_ramp``, at
    weight 1 (so the IK follows the goal exactly)."""
    frames = len(weight)
    held = weight > 0.0
    held[0] = True
    free = np.flatnonzero(~held)
    if free.size == 0:
        return
    anchors = np.flatnonzero(held)
    pos = np.searchsorted(anchors, free)
    before = free - anchors[np.clip(pos - 1, 0, None)]
    after = np.where(pos < anchors.size, anchors[np.clip(pos, None, anchors.size - 1)] - free,
                     frames)  # fmt: skip
    ramp = _smoothstep(np.minimum(before, after) / (cfg.clearance_ramp + 1.0))
    need = np.maximum(cfg.swing_clearance / CM_PER_M - foot[free, 1, 2], 0.0) * ramp
    goal[free] = foot[free]
    goal[free, :, 2] += need[:, None]
    weight[free] = np.where(need > 0.0, 1.0, 0.0)


def clean_motion(motion: Motion, cfg: FootContactConfig | None = None) -> Motion:
    """One motion with its foot contacts planted (see the module docstring)."""
    cfg = cfg or FootContactConfig()
    frames = motion.num_frames
    if frames < 2:
        return motion
    rot = motion.rotations.copy()
    pos = forward_kinematics(motion.offsets, motion.root_positions, rot)
    glob = global_rotations(rot)
    detected = [detect_contacts(pos[:, leg[3]], cfg) for leg in LEGS]
    if cfg.exclusive_steps:
        planned = split_contacts_exclusive(detected, [pos[:, leg[2]] for leg in LEGS], frames,
                                           cfg)  # fmt: skip
    else:
        pairs = zip(detected, LEGS, strict=True)
        planned = [split_contacts(c, pos[:, leg[2]], cfg) for c, leg in pairs]
    for (hip_j, knee_j, ankle_j, toe_j), (contacts, steps) in zip(LEGS, planned, strict=True):
        if not contacts and cfg.swing_clearance <= 0.0:
            continue
        thigh = float(np.linalg.norm(motion.offsets[knee_j]))
        shin = float(np.linalg.norm(motion.offsets[ankle_j]))
        reach = 0.995 * cfg.max_reach * (thigh + shin)
        weight, anchor = contact_weights(contacts, frames, cfg.blend_frames)
        spot = pos[:, [ankle_j, toe_j]].copy()  # planted (ankle, toe) per anchor frame
        if cfg.floor_contacts:  # a foot planted under the floor stands on it instead
            spot[:, :, 2] += np.maximum(-spot[:, 1:, 2], 0.0)
        if cfg.anchor == "mean":
            for start, stop in contacts:
                if start > 0:  # a contact holding frame 0 stays where the given frame is
                    spot[start] = pos[start:stop, [ankle_j, toe_j]].mean(axis=0)
        goal = spot[anchor]  # (T, 2, 3) where the ankle and the toe go at weight 1
        if cfg.lift_blends:  # the target is goal·w + restored·(1 − w): lift = (w − w²)·4h/w
            lift = 4.0 * (cfg.step_height / CM_PER_M) * (1.0 - weight)
            goal[:, :, 2] += np.where((weight > 0.0) & (weight < 1.0), lift, 0.0)[:, None]
        for planted, end, nxt in steps:  # in the air from one segment's spot to the next
            k = np.arange(end, nxt) - end + 1.0
            u = k / (nxt - end + 1.0)  # lift: up and down again on the landing frame
            if cfg.step_rise > 0.0:
                rise = _smoothstep(np.minimum(u, 1.0 - u) / cfg.step_rise)
                h = np.clip((u - cfg.step_rise / 2) / (1.0 - cfg.step_rise), 0.0, 1.0)
            else:  # across: not on the lift-off frame, and there one frame before landing
                rise = np.sin(np.pi * u)
                h = np.clip((k - 1.0) / max(nxt - end - 1.0, 1.0), 0.0, 1.0)
            goal[end:nxt] = spot[planted] + _smoothstep(h)[:, None, None] * (
                spot[nxt] - spot[planted]
            )
            # Lifted above the floor (z = 0) even where the restored foot is below it.
            under = np.maximum(-goal[end:nxt, 1, 2], 0.0)
            lift = under + (cfg.step_height / CM_PER_M) * rise
            goal[end:nxt, :, 2] += lift[:, None]
            goal[end:nxt] = _within_reach(goal[end:nxt], pos[end:nxt, hip_j], reach)
            weight[end:nxt] = 1.0
        if cfg.swing_clearance > 0.0:
            _lift_swings(goal, weight, pos[:, [ankle_j, toe_j]], cfg)
        idx = np.flatnonzero(weight > 0.0)
        if idx.size == 0:
            continue
        w = weight[idx, None]
        p = pos[idx]
        ankle_target = p[:, ankle_j] + w * (goal[idx, 0] - p[:, ankle_j])
        toe_target = p[:, toe_j] + w * (goal[idx, 1] - p[:, toe_j])
        leg = (hip_j, knee_j, ankle_j, toe_j)
        solve_leg(rot, pos, glob, leg, idx, ankle_target, toe_target, p[:, knee_j], thigh,
                  shin, cfg.max_reach, cfg.rotate_ankle)  # fmt: skip
        # The legs are independent chains under the root: the positions of the other leg
        # and the globals used above stay valid.
    return Motion(
        offsets=motion.offsets,
        root_positions=motion.root_positions,
        rotations=rot,
        frame_time=motion.frame_time,
    )


def clean_foot_contacts(
    motions: list[Motion], cfg: FootContactConfig | None = None
) -> list[Motion]:
    """``clean_motion`` of every person's motion."""
    return [clean_motion(m, cfg) for m in motions]
