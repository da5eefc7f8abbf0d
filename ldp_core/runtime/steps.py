"""Procedural recovery steps on the pendulum (numpy only): where and when the feet go.

A person's feet are planned from their hip path (the IPM point mass, 60 Hz) with the
extrapolated centre of mass (Hof 2008, the capture point) ``ξ = x + v / ω``, ``ω = √(g / l)``
(``x``, ``v``: horizontal hip position and velocity, ``l``: rod length). The base of support
is the capsule around the segment between the two planted feet's centres (ankle → toe
midpoints) of radius ``support_radius``. Rules, in continuous time (sub-frame lift-off
times, so that a slightly different push shifts a step a little instead of a whole frame):

* **Trigger**: once the person has reacted (``reaction_s`` of full-speed motion, ∫ activity
  dt; someone whose whole motion adds up to less than ``2·reaction_s`` steps
  proportionally less, smoothly, down to nothing at ``reaction_s``), a step starts at the
  first time (at least the double support after the last landing: ``double_support_s``
  from rest down to ``run_support_s`` at ``fast_speed``) when ξ leaves the base of
  support; or when a planted foot would be farther from its leg's hip joint than
  ``strain`` × the leg's horizontal reach (hip dropped by ``max_drop_m``) by the time a
  swing starting now and the double support after it are over (a fast body must step
  before its stance leg is left behind); or when the hip is calm enough for how far a
  foot is from its *home* spot (its offset from the hip in the first pose: under the hip
  at the person's own stance width, at most ``max_stance_m``; up to ``ahead_m`` ahead
  along the travel counts as home, times cos² of the travel's angle to the facing axis,
  so a long catch step is not taken back but a side-step is; less where the feet would
  then stand more than ``max_stance_m`` apart): slower than
  ``calm_speed + comfort_rate · (distance − home_m)``. One trigger function (the largest
  of the three), so no ordering of rules can flip.
* **Stepping foot**: the first step is taken by the foot on the side ξ moves to when it
  moves sideways (more than ``side_angle_deg`` off the facing axis), else by the trailing
  foot (the one behind along ξ's direction: the unloaded one; the right one when the feet
  are within 2 cm side by side); later steps alternate.
* **Landing**: the *catch* spot — the foot's centre at ξ at the landing time, ``beyond_m``
  further along ξ's direction, shifted sideways by the foot's own half stance width — and
  the *home* spot at the landing time, each kept off the other foot's lateral line (w.r.t.
  the facing, ``min_gap_m``) and within reach of the hip at landing (allowing the hip to
  drop by ``max_drop_m``). The foot goes ``catch_gain`` m towards the catch spot per m by
  which ξ leaves the support during the swing (all the way once that is enough), and the
  rest of the way a settling step towards home (below). So the landing moves at most about
  ``catch_gain`` times as far as ξ does for a slightly different push, however long the
  step (a blend of the two spots by a ramp of the excess moved a 0.35 m apart landing by
  centimetres for millimetres of ξ).
* **Swing**: from ``max_swing_s`` (a step from rest) down to ``swing_s`` at a hip speed of
  ``fast_speed`` (smoothstep of the mean hip speed during the swing): people's cadence
  rises with their speed, so a strong push gives quick, long strides; the foot moves on a
  minimum-jerk profile and is lifted on a ``sin(π·phase)`` bell of up to ``lift_m``; the
  other foot stays planted (no skating).
* **Settling strength**: a settling step goes the fraction ``smoothstep((home distance −
  home_m) / home_ramp_m) · c`` of the way home, ``c = smoothstep(margin / calm_ramp)`` of
  the settling or the reach condition (whichever holds more clearly just after the
  trigger); a foot's lift grows with its step's length only. So a step grows from nothing
  (no threshold whose flip changes the outcome); steps shorter than ``min_step_m`` are not
  taken (the same foot is considered again a moment later, the other one if it is more
  than ``switch_m`` farther from home).

Units: m, s; world +z up; feet indices 0 = right leg (joints 14–17), 1 = left (18–21).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..skeleton import ANKLES, FPS, GRAVITY, HIP, TOES


@dataclass(frozen=True)
class StepConfig:
    """Settings of the step planner (see the module docstring); m, s, degrees."""

    support_radius: float = 0.10  # m: base of support around the feet's centres
    reaction_s: float = 0.15  # s of full-speed motion before the first step
    double_support_s: float = 0.08  # s with both feet planted between two steps (at rest)
    run_support_s: float = 0.02  # s of double support at ``fast_speed``
    side_angle_deg: float = 35.0  # ξ more than this off the facing axis: a side-step
    beyond_m: float = 0.05  # m: the foot lands this far beyond ξ
    min_gap_m: float = 0.10  # m: least lateral distance between the feet (no crossing)
    max_drop_m: float = 0.08  # m: how far the hip may drop to reach a long step
    max_heel_m: float = 0.06  # m: how far a planted heel may rise (pivoting on the toe)
    reach: float = 0.99  # fraction of thigh + shin a leg may stretch to
    swing_s: float = 0.24  # s: swing time at a run (hip at ``fast_speed`` or faster)
    max_swing_s: float = 0.45  # s: swing time of a step from rest
    fast_speed: float = 1.6  # m/s: hip speed from which swings are shortest
    strain: float = 0.85  # step before a planted foot gets farther than this x its reach
    lift_m: float = 0.08  # m: highest lift of the foot (long steps)
    ramp_m: float = 0.04  # m: a leg's strain over which a reach step grows to full
    catch_gain: float = 2.0  # m of catch step per m of ξ's excess over the support
    min_step_m: float = 0.005  # m: shorter steps are not taken
    switch_m: float = 0.03  # m: a foot this much farther from home settles first instead
    calm_speed: float = 0.10  # m/s: hip speed below which the feet settle home
    comfort_rate: float = 1.0  # m/s per m: a foot far from home settles at higher speeds
    calm_ramp: float = 0.03  # m/s (m): how clearly calm before a settling step is full
    home_m: float = 0.04  # m: a foot nearer its home spot than this stays
    ahead_m: float = 0.05  # m: a foot this far ahead of home (along the travel) is home
    max_stance_m: float = 0.30  # m: widest stance a foot settles into (ankles apart)
    home_ramp_m: float = 0.12  # m: settling steps grow from nothing to full over this
    max_steps: int = 40  # per person and shot


class Step(NamedTuple):
    """One planned step: ``foot`` (0 right, 1 left), lift-off and landing times ``t0``,
    ``t1`` (s from frame 0), ankle xy ``start``/``end`` (m, world), lift (m), ``kind``
    ('balance': catching the capture point or a leg's reach; 'settle')."""

    foot: int
    t0: float
    t1: float
    start: np.ndarray
    end: np.ndarray
    lift: float
    kind: str


class FootPlan(NamedTuple):
    """Planned feet of one person: ankle and toe positions ``(T, 2, 3)`` m (world) per
    60 Hz frame and the steps."""

    ankles: np.ndarray
    toes: np.ndarray
    steps: list[Step]


def smoothstep(x):
    """``3x² − 2x³`` of ``x`` clipped to [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _min_jerk(p):
    p = np.clip(p, 0.0, 1.0)
    return p * p * p * (10.0 + p * (-15.0 + 6.0 * p))


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points ``(T, 2)`` from the segment a–b (``(2,)`` each)."""
    ab = b - a
    denom = float(ab @ ab)
    s = np.zeros(len(points)) if denom < 1e-12 else np.clip((points - a) @ ab / denom, 0, 1)
    return np.linalg.norm(points - (a + s[:, None] * ab), axis=-1)


def _first_crossing(values: np.ndarray, t_from: float) -> float | None:
    """Earliest continuous time ≥ ``t_from`` (frames) where the linearly interpolated
    ``values`` ``(T,)`` are > 0, or None."""
    frames = len(values)
    k0 = int(math.floor(t_from))
    if k0 >= frames - 1:
        return None
    w = t_from - k0
    start = (1.0 - w) * values[k0] + w * values[k0 + 1]
    if start > 0.0:
        return t_from
    later = np.flatnonzero(values[k0 + 1 :] > 0.0)
    if later.size == 0:
        return None
    k = k0 + 1 + int(later[0])
    lo_t, lo_v = (t_from, start) if k == k0 + 1 else (k - 1.0, values[k - 1])
    return lo_t + (k - lo_t) * (-lo_v) / max(values[k] - lo_v, 1e-12)


def _at(series: np.ndarray, t: float) -> np.ndarray:
    """Linear interpolation of a per-frame series ``(T, ...)`` at continuous frame ``t``."""
    t = min(max(t, 0.0), len(series) - 1.0)
    k = min(int(math.floor(t)), len(series) - 2) if len(series) > 1 else 0
    w = t - k
    return series[k] if len(series) == 1 else (1.0 - w) * series[k] + w * series[k + 1]


def plan_feet(
    hip: np.ndarray,
    rod: np.ndarray,
    first: np.ndarray,
    legs: np.ndarray,
    activity: np.ndarray,
    cfg: StepConfig | None = None,
) -> FootPlan:
    """Plan one person's feet (module docstring).

    hip: ``(T, 3)`` hip (root joint) path m, world, 60 Hz; rod: ``(T,)`` rod length m;
    first: ``(22, 3)`` joint positions of the first pose (frame 0); legs: ``(2,)`` thigh +
    shin length m (right, left); activity: ``(T,)`` in [0, 1], how much the body moves
    (``body_stage.activity``). Frame 0's feet are the first pose's.
    """
    cfg = cfg or StepConfig()
    frames = len(hip)
    ankle0 = first[list(ANKLES)]  # (2, 3)
    toe0 = first[list(TOES)]
    foot_vec = toe0 - ankle0  # kept for the whole shot (the pendulum does not turn)
    center_off = 0.5 * foot_vec[:, :2]
    side = first[18, :2] - first[14, :2]  # right hip → left hip
    left = side / max(float(np.linalg.norm(side)), 1e-9)
    home = ankle0[:, :2] - first[HIP, :2]  # each ankle's offset from the hip
    lateral = home @ left  # a wide first stance comes home at most max_stance_m wide
    spread = lateral[1] - lateral[0]
    if spread > cfg.max_stance_m:
        home += ((spread - cfg.max_stance_m) / 2.0) * np.outer([1.0, -1.0], left)
    hip_j = first[[14, 18]] - first[HIP]  # leg hip joints' offsets from the hip
    width = float(abs((ankle0[1, :2] - ankle0[0, :2]) @ left))
    min_gap = min(cfg.min_gap_m, 0.8 * width)
    ankles = np.repeat(ankle0[None], frames, axis=0)
    toes = np.repeat(toe0[None], frames, axis=0)
    steps: list[Step] = []
    if frames < 3 or not np.any(activity > 0.0):
        return FootPlan(ankles, toes, steps)
    xy = hip[:, :2]
    vel = np.gradient(xy, 1.0 / FPS, axis=0)
    xi = xy + vel / np.sqrt(GRAVITY / np.maximum(rod, 0.3))[:, None]
    speed = np.linalg.norm(vel, axis=-1)
    moved = np.cumsum(activity) / FPS
    react = _first_crossing(moved - cfg.reaction_s, 0.0)
    # Someone who barely moves never reaches the full reaction: their steps shrink smoothly
    # with how much they moved (no gate between stepping and not stepping).
    ready = float(smoothstep(moved[-1] / cfg.reaction_s - 1.0))
    if react is None or ready <= 0.0:
        return FootPlan(ankles, toes, steps)
    disp = xy - xy[0]
    travel = disp / np.maximum(np.linalg.norm(disp, axis=-1), 1e-9)[:, None]
    # Only along the facing axis (cos² of the travel's angle to it): a side-step is
    # taken back to the person's own stance width.
    facing = np.array([left[1], -left[0]])
    # ... and never so far that the feet end farther apart than max_stance_m.
    ahead = np.clip(cfg.max_stance_m - np.linalg.norm(home[1] - home[0]), 0.0, cfg.ahead_m)
    allow = ahead * smoothstep(np.linalg.norm(disp, axis=-1) / 0.1) * (travel @ facing) ** 2
    feet = ankle0[:, :2].copy()
    t_free = react
    last: int | None = None
    window = int(cfg.max_swing_s * FPS) + 2
    calm_window = int(cfg.double_support_s * FPS) + 2
    # Swing time from the hip speed (faster: shorter swings, as people's cadence rises),
    # and where each leg's hip joint will be when a swing starting at frame k lands.
    fast = smoothstep(speed / cfg.fast_speed)
    swing_of = cfg.max_swing_s - (cfg.max_swing_s - cfg.swing_s) * fast
    support_of = cfg.double_support_s - (cfg.double_support_s - cfg.run_support_s) * fast
    lands = np.arange(frames) + (swing_of + support_of) * FPS
    ahead_hip = np.stack([np.interp(lands, np.arange(frames), hip[:, i]) for i in range(3)], -1)
    joint_xy = ahead_hip[None, :, :2] + hip_j[:, None, :2]  # (2, T, 2)
    lift_h = ahead_hip[None, :, 2] + hip_j[:, None, 2] - cfg.max_drop_m - ankle0[:, None, 2]
    room = np.sqrt(np.maximum((cfg.reach * legs[:, None]) ** 2 - lift_h**2, 0.0))  # (2, T)
    for _ in range(4 * cfg.max_steps):
        if len(steps) >= cfg.max_steps:
            break
        centers = feet + center_off
        excess = _segment_distance(xi, centers[0], centers[1]) - cfg.support_radius
        away = np.stack([_home_gap(feet[f] - xy - home[f], travel, allow)[0] for f in (0, 1)])
        away = away.max(axis=0) - cfg.home_m
        # Calm enough to settle: the farther a foot is from home, the sooner (continuous).
        settle = np.minimum(cfg.calm_speed + cfg.comfort_rate * away - speed, away)
        # Reach: a planted foot would be out of its leg's reach when a swing starting now
        # lands (the swing foot has to lift first, or the stance foot would be dragged).
        strain = (np.linalg.norm(joint_xy - feet[:, None], axis=-1) - cfg.strain * room).max(0)
        t0 = _first_crossing(np.maximum(np.maximum(excess, settle), strain), t_free)
        if t0 is None or t0 >= frames - 1:
            break
        k = int(t0)
        out = float(max(excess[k : k + window].max(), 0.0))  # m: how far ξ leaves
        # Settling only as clearly as its trigger holds (a grazing capture-point trigger
        # while the hip still moves does not borrow the later settling step).
        calm = float(smoothstep(settle[k : k + calm_window].max() / cfg.calm_ramp))
        strained = float(smoothstep(strain[k : k + calm_window].max() / cfg.ramp_m))
        center = 0.5 * (centers[0] + centers[1])
        foot = _choose_foot(_at(xi, t0) - center, centers, left, last, cfg)
        other = 1 - foot
        start = feet[foot].copy()
        target = start
        swing = float(_at(swing_of, t0))
        for _ in range(3):  # swing time <-> the hip speed during it
            t1 = t0 + swing * FPS
            x_land = _at(xi, t1)
            u = x_land - center
            u = u / max(float(np.linalg.norm(u)), 1e-9)
            catch = x_land + cfg.beyond_m * u + (home[foot] @ left) * left - center_off[foot]
            gap, along = _home_gap(start - _at(xy, t1) - home[foot], _at(travel, t1),
                                   _at(allow, t1))  # fmt: skip
            rest = _at(xy, t1) + home[foot] + along
            hip_land = _at(hip, t1) + hip_j[foot]
            catch = _placed(catch, feet[other], left, foot, min_gap, hip_land, ankle0, legs, cfg)
            rest = _placed(rest, feet[other], left, foot, min_gap, hip_land, ankle0, legs, cfg)
            off_home = float(gap) - cfg.home_m
            homing = float(smoothstep(off_home / cfg.home_ramp_m))
            settling = homing * max(calm, strained)
            # The catch goes catch_gain m per m of ξ's excess (all the way once that is
            # enough), the rest of the way a settling step: the landing moves at most
            # about catch_gain times as fast as ξ does, whatever the step's length.
            balance = min(
                1.0, cfg.catch_gain * out / max(float(np.linalg.norm(catch - start)), 1e-9)
            )
            target = start + ready * (
                balance * (catch - start) + (1.0 - balance) * settling * (rest - start)
            )
            mean_speed = float(np.linalg.norm(_at(xy, t1) - _at(xy, t0))) / swing
            swing = cfg.max_swing_s - (cfg.max_swing_s - cfg.swing_s) * float(
                smoothstep(mean_speed / cfg.fast_speed)
            )
        t1 = t0 + swing * FPS
        length = float(np.linalg.norm(target - start))
        if length < cfg.min_step_m:  # too small to take: look again a moment later,
            t_free = t0 + cfg.double_support_s * FPS
            need = [
                _home_gap(feet[f] - _at(xy, t0) - home[f], _at(travel, t0), _at(allow, t0))[0]
                for f in (0, 1)
            ]  # with the other foot if it is clearly farther from home (no deadlock)
            if need[other] > need[foot] + cfg.switch_m:
                last = foot
            continue
        last = foot
        lift = min(1.0, length / 0.1) * cfg.lift_m * (0.6 + 0.4 * min(1.0, length / 0.6))
        kind = "balance" if max(balance, strained) >= 0.5 else "settle"
        steps.append(Step(foot, t0 / FPS, t1 / FPS, start, target, lift, kind))
        _swing(ankles, toes, foot, t0, t1, start, target, lift, ankle0[foot], foot_vec[foot])
        feet[foot] = target
        t_free = t1 + float(_at(support_of, t1)) * FPS
    return FootPlan(ankles, toes, steps)


def _home_gap(offset, travel, allow):
    """How far a foot is from home, ``offset`` = foot − home (``(..., 2)`` m), when up to
    ``allow`` (``(...)`` m) ahead along the unit ``travel`` direction counts as home.
    Returns (distance ``(...)``, the allowed part ``(..., 2)`` the foot may stay ahead)."""
    ahead = np.clip(np.sum(offset * travel, axis=-1), 0.0, allow)
    along = ahead[..., None] * travel
    return np.linalg.norm(offset - along, axis=-1), along


def _choose_foot(direction, centers, left, last, cfg) -> int:
    """The foot that steps: the other one than the last step's; for the first, the one on
    the side ξ moves to (a side-step), else the trailing one, the right one when the feet
    are side by side along ξ's direction (within 2 cm: a fixed choice, no near-tie)."""
    if last is not None:
        return 1 - last
    norm = float(np.linalg.norm(direction))
    lateral = float(direction @ left)
    if norm > 1e-9 and abs(lateral) > norm * math.sin(math.radians(cfg.side_angle_deg)):
        return 1 if lateral > 0 else 0
    along = (centers - centers.mean(axis=0)) @ (direction / max(norm, 1e-9))
    if abs(along[0] - along[1]) < 0.02:  # side by side: the right foot (a fixed choice)
        return 0
    return int(np.argmin(along))


def _placed(goal, other, left, foot, gap, hip_joint, ankle0, legs, cfg):
    """A landing spot kept on the foot's own side (``_no_crossing``) and within reach of
    the hip joint at landing (``_reachable``)."""
    goal = _no_crossing(goal, other, left, foot, gap)
    return _reachable(goal, hip_joint, ankle0[foot, 2], legs[foot], cfg)


def _no_crossing(goal, other, left, foot, gap):
    """Keep foot ``foot``'s ankle xy at least ``gap`` m on its own side of the other's."""
    lat = float((goal - other) @ left)
    want = gap if foot == 1 else -gap
    if (foot == 1 and lat < gap) or (foot == 0 and lat > -gap):
        goal = goal + (want - lat) * left
    return goal


def _reachable(goal, hip_joint, ankle_z, leg, cfg):
    """Ankle xy pulled towards the hip joint so that the leg (``leg`` m) reaches it with
    the hip dropped by at most ``max_drop_m``."""
    height = hip_joint[2] - cfg.max_drop_m - ankle_z
    room = math.sqrt(max((cfg.reach * leg) ** 2 - height**2, 0.0))
    flat = goal - hip_joint[:2]
    dist = float(np.linalg.norm(flat))
    if dist <= room:
        return goal
    return hip_joint[:2] + flat * (room / dist)


def _swing(ankles, toes, foot, t0, t1, start, end, lift, ankle0, foot_vec) -> None:
    """Write a step's swing (frames in (t0, t1)) and the landed foot (frames ≥ t1)."""
    frames = len(ankles)
    k = np.arange(int(math.floor(t0)) + 1, frames)
    if k.size == 0:
        return
    p = np.clip((k - t0) / max(t1 - t0, 1e-9), 0.0, 1.0)
    xy = start + _min_jerk(p)[:, None] * (end - start)
    z = ankle0[2] + lift * np.sin(np.pi * p)
    ankles[k, foot, :2] = xy
    ankles[k, foot, 2] = z
    toes[k, foot] = ankles[k, foot] + foot_vec
