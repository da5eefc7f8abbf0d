"""Motion statistics for judging how real a predicted push reaction looks (issue 14).

Pure numpy. Inputs are world joint positions of the 22-joint FZJ skeleton
(``ldp_core.skeleton``): one person ``(T, 22, 3)`` or a group ``(N, T, 22, 3)``, metres,
+z up, the floor at z = 0, frame k at k / fps s (``fps`` is 60 for FZJ Push; any rate
works, every threshold is in metres or seconds). Directions are world azimuths in degrees,
counter-clockwise from +x seen from above. The definitions follow
``../shared/docs/REALISM_FACTS.md``:

* **Hip** = joint 0. *Travel* at frame k: horizontal distance of the hip from frame 0.
  *Hip speed* ``hip_speed``: horizontal speed over a window of ``SPEED_WINDOW_S`` (4 frames
  at 60 Hz), centred on the frame and shifted to stay inside the clip (so the last frame's
  speed is the mean over the last 4 frame intervals).
* **Feet**: right = ankle 16 + toe 17, left = ankle 20 + toe 21. A joint's *lift* is its
  height above its own height at frame 0 (its standing height); a foot's lift is the
  *lower* of its two joints' lifts (the whole foot is off the floor only when heel and toe
  both are: a heel raise on the toes is not a lift).
* **Off the floor** (per frame interval k → k+1): the foot is off the floor when *both* its
  joints move faster than ``CONTACT_SPEED_M_S`` (3-D; while either heel or toe stays put,
  the foot rolls on it and is on the floor), or when it is lifted more than ``LIFT_M`` at
  both ends of the interval (hovering). Off-runs split by at most ``MERGE_GAP_S`` on the
  floor are one run.
* **A step** is an off-run that ends with the foot on the floor again before the clip ends
  ("lands again") during which the foot lifts more than ``LIFT_M`` (3 cm) or after which
  it stands more than ``MOVE_M`` (5 cm, horizontal, midpoint of ankle and toe) from where it
  left. Lift-off frame s = the last frame on the floor, landing frame e = the first frame
  on the floor again; swing time = (e − s) / fps; step length = the horizontal travel of the
  foot's midpoint from s to e; step direction = its azimuth. Off-runs that are no step
  (small jitter, or a swing still in the air at the end) are not counted.
* **A hop (a step in place)** is a step whose foot travel is below ``MOVE_M`` (it
  qualified by lifting only), or a step during which the other foot is airborne as well
  (both feet lifted more than ``AIRBORNE_M``, 4 cm, at the same frame: a jump).
* **Steps under way at the end**: off-runs still in the air at the last frame that have
  already lifted > 3 cm or moved > 5 cm (the recordings stop mid-stride); not steps.
  *Airborne frames*: both feet lifted more than ``AIRBORNE_M`` at once, whether they land
  or not (a body hovering with both feet up never lands, so it has no hop).
* **Crossed legs**: at some frame the feet's lateral order is swapped: the left foot's
  midpoint lies right of the right foot's, measured along the pelvis's left axis of that
  frame (right hip 14 → left hip 18, horizontal).
* **Foot under the floor**: the lowest ankle or toe height over the clip below
  ``-FLOOR_M`` (−1 cm).
* **At rest**: hip speed below ``REST_SPEED_M_S`` (0.05 m/s) from some frame to the end.
* **Natural standing pose** at a frame: each ankle (the heel joint) within
  ``STAND_HEIGHT_M`` (2.5 cm) of its standing height, ankles at most ``STAND_ANKLES_M``
  (0.35 m) apart horizontally, each knee's flexion (angle between thigh 14→15 / 18→19 and
  shin 15→16 / 19→20) at most ``STAND_KNEE_DEG`` (20°).
* **Group**: the front person = the one whose frame-0 hip lies farthest along the push;
  torso distance = the smallest 3-D distance between two people's hip–neck segments
  (joints 0 → 4) over all frames; head distance = the smallest distance between two heads
  (joint 5).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .errors import SceneError
from .kinematics import segment_distances
from .skeleton import HEAD, HIP, NECK, NUM_JOINTS

#: (ankle, toe) joints of each foot, and the hip and knee above them.
FEET = {"right": (16, 17), "left": (20, 21)}
LEGS = {"right": (14, 15, 16), "left": (18, 19, 20)}
LIFT_M = 0.03
MOVE_M = 0.05
#: A planted recorded foot creeps at up to ~0.1 m/s while the body leans over it (training
#: split); a swing moves at 0.3–2 m/s.
CONTACT_SPEED_M_S = 0.15
MERGE_GAP_S = 2 / 60
#: Both feet higher than this at once: nobody is on the floor (a jump). The recordings'
#: running strides reach 3.6 cm (training split, one trial), their other frames < 3 cm.
AIRBORNE_M = 0.04
FLOOR_M = 0.01
SPEED_WINDOW_S = 4 / 60
REST_SPEED_M_S = 0.05
STAND_HEIGHT_M = 0.025
STAND_ANKLES_M = 0.35
STAND_KNEE_DEG = 20.0
#: Travel along the push below this counts as ending behind the start (m).
BEHIND_M = 0.02
#: The front person "moves" when their hip gets this far from its start (m).
FRONT_MOVES_M = 0.05


@dataclass(frozen=True)
class Step:
    """One step of one foot: frames at the clip's fps, metres, seconds, degrees."""

    foot: str
    lift_off: int
    landing: int
    swing_s: float
    length_m: float
    direction_deg: float
    lift_m: float
    hop: bool


def check_person(positions, what: str = "positions") -> np.ndarray:
    """One person's joint positions ``(T, 22, 3)`` m (T ≥ 2) as float64, or ``SceneError``."""
    arr = np.asarray(positions, dtype=np.float64)
    if arr.ndim != 3 or arr.shape[1:] != (NUM_JOINTS, 3) or arr.shape[0] < 2:
        raise SceneError(f"{what}: expected joint positions (T >= 2, 22, 3) in m, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise SceneError(f"{what}: contains NaN or inf")
    return arr


def check_group(positions, what: str = "positions") -> np.ndarray:
    """A group's joint positions ``(N, T, 22, 3)`` m as float64, or ``SceneError``."""
    arr = np.asarray(positions, dtype=np.float64)
    if arr.ndim != 4 or arr.shape[2:] != (NUM_JOINTS, 3) or arr.shape[1] < 2 or not len(arr):
        raise SceneError(
            f"{what}: expected joint positions (N >= 1, T >= 2, 22, 3) in m, got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise SceneError(f"{what}: contains NaN or inf")
    return arr


def _check_fps(fps) -> float:
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not fps > 0:
        raise SceneError(f"fps: expected a positive number of frames per second, got {fps!r}")
    return float(fps)


def unit(direction_deg: float) -> np.ndarray:
    """Horizontal unit vector (2,) of a world azimuth (deg)."""
    a = math.radians(direction_deg)
    return np.array([math.cos(a), math.sin(a)])


def angle_between(a_deg: float, b_deg: float) -> float:
    """Smallest absolute difference of two azimuths (deg, 0 … 180)."""
    return abs((a_deg - b_deg + 180.0) % 360.0 - 180.0)


# ---------------------------------------------------------------- hip


def hip_speed(positions, fps: float = 60) -> np.ndarray:
    """Horizontal hip speed (T,) m/s over a ``SPEED_WINDOW_S`` window kept inside the clip."""
    pos = check_person(positions)
    fps = _check_fps(fps)
    hip = pos[:, HIP, :2]
    t = len(hip)
    w = min(t - 1, max(1, round(SPEED_WINDOW_S * fps)))
    start = np.clip(np.arange(t) - w // 2, 0, t - 1 - w)
    return np.linalg.norm(hip[start + w] - hip[start], axis=-1) * fps / w


def hip_travel(positions, frame: int = -1) -> float:
    """Horizontal distance (m) of the hip at ``frame`` (clipped to the clip) from frame 0."""
    pos = check_person(positions)
    k = min(frame, len(pos) - 1) if frame >= 0 else len(pos) + frame
    return float(np.linalg.norm(pos[max(k, 0), HIP, :2] - pos[0, HIP, :2]))


def rest_frame(speed: np.ndarray) -> int | None:
    """First frame from which a speed series (T,) m/s stays below ``REST_SPEED_M_S`` to the
    end; None if it is still above at the last frame."""
    moving = np.flatnonzero(np.asarray(speed) >= REST_SPEED_M_S)
    if moving.size == 0:
        return 0
    if moving[-1] == len(speed) - 1:
        return None
    return int(moving[-1] + 1)


# ---------------------------------------------------------------- feet


def foot_lift(positions, foot: str) -> np.ndarray:
    """The lift (T,) m of a foot: the lower of its ankle's and toe's heights above their
    frame-0 heights."""
    pos = check_person(positions)
    joints = list(FEET[foot])
    return (pos[:, joints, 2] - pos[:1, joints, 2]).min(axis=-1)


def _off_intervals(pos: np.ndarray, foot: str, fps: float) -> np.ndarray:
    """(T−1,) bool: the foot is off the floor in interval k → k+1 (module docstring)."""
    joints = list(FEET[foot])
    speed = np.linalg.norm(np.diff(pos[:, joints], axis=0), axis=-1) * fps  # (T-1, 2)
    moving = speed.min(axis=-1) > CONTACT_SPEED_M_S
    lift = (pos[:, joints, 2] - pos[:1, joints, 2]).min(axis=-1)
    hovering = (lift[:-1] > LIFT_M) & (lift[1:] > LIFT_M)
    off = moving | hovering
    gap = max(1, round(MERGE_GAP_S * fps))
    for a, b in _runs(~off):  # short stops between two off intervals belong to the swing
        if a > 0 and b < len(off) and b - a <= gap:
            off[a:b] = True
    return off


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs [a, b) of True in a 1-D bool array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def off_floor(positions, fps: float = 60) -> dict[str, np.ndarray]:
    """Per foot ("right", "left"): (T−1,) bool, off the floor in interval k → k+1."""
    pos = check_person(positions)
    fps = _check_fps(fps)
    return {foot: _off_intervals(pos, foot, fps) for foot in FEET}


def detect_steps(positions, fps: float = 60) -> list[Step]:
    """Every step of both feet (module docstring), ordered by lift-off frame."""
    return _steps(check_person(positions), _check_fps(fps))[0]


def _steps(pos: np.ndarray, fps: float) -> tuple[list[Step], int]:
    """(steps, number of steps under way at the end)."""
    lifts = {foot: foot_lift(pos, foot) for foot in FEET}
    airborne = np.all([lifts[f] > AIRBORNE_M for f in FEET], axis=0)  # (T,)
    steps, under_way = [], 0
    for foot, (ankle, toe) in FEET.items():
        mid = 0.5 * (pos[:, ankle, :2] + pos[:, toe, :2])
        for s, e in _runs(_off_intervals(pos, foot, fps)):
            lift = float(lifts[foot][s : e + 1].max())
            delta = mid[e] - mid[s]
            length = float(np.linalg.norm(delta))
            if lift <= LIFT_M and length <= MOVE_M:
                continue
            if e >= len(pos) - 1:  # still off the floor in the last interval: not landed
                under_way += 1
                continue
            hop = length < MOVE_M or bool(airborne[s : e + 1].any())
            steps.append(
                Step(
                    foot=foot,
                    lift_off=s,
                    landing=e,
                    swing_s=(e - s) / fps,
                    length_m=length,
                    direction_deg=math.degrees(math.atan2(delta[1], delta[0])),
                    lift_m=lift,
                    hop=hop,
                )
            )
    return sorted(steps, key=lambda st: (st.lift_off, st.foot)), under_way


def lateral_separation(positions) -> np.ndarray:
    """(T,) m: the left foot's midpoint minus the right foot's, along the pelvis's left axis
    (right hip 14 → left hip 18, horizontal) of each frame; < 0 means crossed legs."""
    pos = check_person(positions)
    left_axis = pos[:, LEGS["left"][0], :2] - pos[:, LEGS["right"][0], :2]
    norm = np.linalg.norm(left_axis, axis=-1, keepdims=True)
    left_axis = left_axis / np.maximum(norm, 1e-9)
    mid = {f: 0.5 * (pos[:, a, :2] + pos[:, t, :2]) for f, (a, t) in FEET.items()}
    return np.sum((mid["left"] - mid["right"]) * left_axis, axis=-1)


def lowest_foot_height(positions) -> float:
    """Lowest ankle or toe height (m) over the clip (the floor is z = 0)."""
    pos = check_person(positions)
    joints = [j for pair in FEET.values() for j in pair]
    return float(pos[:, joints, 2].min())


def knee_flexion_deg(positions) -> np.ndarray:
    """(..., 2) knee flexion (deg) of the right and left leg: the angle between the thigh
    (hip → knee) and the shin (knee → ankle); 0 = a straight leg. positions (..., 22, 3)."""
    pos = np.asarray(positions, dtype=np.float64)
    out = []
    for hip, knee, ankle in LEGS.values():
        thigh = pos[..., knee, :] - pos[..., hip, :]
        shin = pos[..., ankle, :] - pos[..., knee, :]
        cos = np.sum(thigh * shin, axis=-1) / np.maximum(
            np.linalg.norm(thigh, axis=-1) * np.linalg.norm(shin, axis=-1), 1e-12
        )
        out.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return np.stack(out, axis=-1)


def standing_pose(positions, frame: int = -1) -> dict:
    """Is ``frame`` a natural standing pose (module docstring)? Heights relative to frame 0.

    Returns ``heel_rise_m`` (largest |ankle height − standing height| of the two feet),
    ``ankle_distance_m``, ``knee_flexion_deg`` (the larger knee), and ``heels_ok``,
    ``ankles_ok``, ``knees_ok``, ``natural`` (all three).
    """
    pos = check_person(positions)
    p = pos[frame]
    ankles = [FEET["right"][0], FEET["left"][0]]
    heel = float(np.abs(p[ankles, 2] - pos[0, ankles, 2]).max())
    apart = float(np.linalg.norm(p[ankles[0], :2] - p[ankles[1], :2]))
    knee = float(knee_flexion_deg(p).max())
    result = {
        "heel_rise_m": heel,
        "ankle_distance_m": apart,
        "knee_flexion_deg": knee,
        "heels_ok": heel <= STAND_HEIGHT_M,
        "ankles_ok": apart <= STAND_ANKLES_M,
        "knees_ok": knee <= STAND_KNEE_DEG,
    }
    result["natural"] = result["heels_ok"] and result["ankles_ok"] and result["knees_ok"]
    return result


# ---------------------------------------------------------------- one person


def person_stats(positions, fps: float = 60, onset_frame: int = 0, push_deg: float = 0.0) -> dict:
    """Motion statistics of one person ``(T, 22, 3)`` m pushed from ``onset_frame`` towards
    the azimuth ``push_deg`` (deg). Plain floats, ints, bools and lists (JSON-ready):

    travel_end_m, travel_0_25_m (0.25 s after onset, clipped to the clip),
    travel_along_push_m (end, signed), hip_speed_end_m_s, peak_hip_speed_m_s,
    rest_s (time from the onset to rest; None if moving at the end), steps (list of Step
    dicts with ``direction_error_deg`` vs the push), num_steps, steps_under_way, hops,
    airborne_frames (both feet lifted > ``AIRBORNE_M`` at once, landed or not),
    feet_up_at_end (feet lifted > ``LIFT_M`` at the last frame), crossed_frames,
    min_lateral_separation_m, lowest_foot_m, under_floor.
    """
    pos = check_person(positions)
    fps = _check_fps(fps)
    speed = hip_speed(pos, fps)
    hip = pos[:, HIP, :2]
    steps = []
    found, under_way = _steps(pos, fps)
    for st in found:
        record = asdict(st)
        record["direction_error_deg"] = angle_between(st.direction_deg, push_deg)
        steps.append(record)
    sep = lateral_separation(pos)
    lifts = np.stack([foot_lift(pos, foot) for foot in FEET])  # (2, T)
    rest = rest_frame(speed)
    lowest = lowest_foot_height(pos)
    return {
        "frames": len(pos),
        "travel_end_m": hip_travel(pos, -1),
        "travel_0_25_m": hip_travel(pos, onset_frame + round(0.25 * fps)),
        "travel_along_push_m": float((hip[-1] - hip[0]) @ unit(push_deg)),
        "max_travel_m": float(np.linalg.norm(hip - hip[0], axis=-1).max()),
        "hip_speed_end_m_s": float(speed[-1]),
        "peak_hip_speed_m_s": float(speed.max()),
        "rest_s": None if rest is None else max(0.0, (rest - onset_frame) / fps),
        "steps": steps,
        "num_steps": len(steps),
        "steps_under_way": under_way,
        "hops": sum(s["hop"] for s in steps),
        "airborne_frames": int(np.sum(lifts.min(axis=0) > AIRBORNE_M)),
        "feet_up_at_end": int(np.sum(lifts[:, -1] > LIFT_M)),
        "crossed_frames": int(np.sum(sep < 0.0)),
        "min_lateral_separation_m": float(sep.min()),
        "lowest_foot_m": lowest,
        "under_floor": lowest < -FLOOR_M,
    }


# ---------------------------------------------------------------- groups


def closest_approach(positions) -> dict:
    """Smallest torso (hip–neck segment) and head distances (m) between any two people of
    ``(N, T, 22, 3)`` over all frames; None for one person."""
    pos = check_group(positions)
    n = len(pos)
    if n < 2:
        return {"min_torso_m": None, "min_head_m": None}
    i, j = np.triu_indices(n, 1)
    torso = segment_distances(pos[i, :, HIP], pos[i, :, NECK], pos[j, :, HIP], pos[j, :, NECK])
    head = np.linalg.norm(pos[i, :, HEAD] - pos[j, :, HEAD], axis=-1)
    return {"min_torso_m": float(torso.min()), "min_head_m": float(head.min())}


def group_stats(
    positions, fps: float = 60, pushed: int = 0, push_deg: float = 0.0, onset_frame: int = 0
) -> dict:
    """Group statistics of ``(N, T, 22, 3)`` m, person ``pushed`` pushed towards
    ``push_deg`` from ``onset_frame``:

    front (index), front_travel_m (largest hip distance from its start), front_moves
    (> 5 cm), pushed_travel_m (end), pushed_behind (ends > 2 cm behind its start along the
    push), pushed_share (pushed person's end travel / the largest end travel of anybody
    else), min_torso_m, min_head_m, rest_s (time from the onset until everybody is at rest;
    None if somebody moves at the end).
    """
    pos = check_group(positions)
    fps = _check_fps(fps)
    direction = unit(push_deg)
    hips = pos[:, :, HIP, :2]
    along0 = hips[:, 0] @ direction
    front = int(np.argmax(along0))
    distance = np.linalg.norm(hips - hips[:, :1], axis=-1)  # (N, T)
    end = distance[:, -1]
    others = np.delete(end, pushed)
    rest_frames = [rest_frame(hip_speed(p, fps)) for p in pos]
    rest = None if any(r is None for r in rest_frames) else max(rest_frames)
    return {
        "front": front,
        "front_travel_m": float(distance[front].max()),
        "front_moves": bool(distance[front].max() > FRONT_MOVES_M) and front != pushed,
        "pushed_travel_m": float(end[pushed]),
        "pushed_along_m": float((hips[pushed, -1] - hips[pushed, 0]) @ direction),
        "pushed_behind": bool((hips[pushed, -1] - hips[pushed, 0]) @ direction < -BEHIND_M),
        "pushed_share": float(end[pushed] / max(others.max(), 1e-9)) if others.size else None,
        **closest_approach(pos),
        "rest_s": None if rest is None else max(0.0, (rest - onset_frame) / fps),
    }
