"""The body stage: full-body motions from pendulum trajectories (numpy + onnxruntime).

One stage for trials (``ldp evaluate``), scenes (``ScenePredictor``) and the Ray engine, run
after the IPM rollout: **restoration** (the two CVAEs, ``Restorer``) → **feet** →
**settling** → **resampling** to the scene's frame rate. ``BodyStage(restorer,
config).run(people, progress)`` takes one ``BodyInput`` per person and returns one ``Motion``
per person. Each person's body depends on their own pendulum only.

Two regimes (``BodyInput.protocol``), each with the feet variant that measured best
(``BodyConfig``; docs/restoration.md, "Foot contact cleanup"):

* **Dataset protocol** (``ldp evaluate``, ``generalized`` pushes): the restoration as
  trained, then ``protocol_feet``: ``"cleanup"`` (``foot_contact.clean_motion``: plant the
  restored feet, quick re-plants) or ``"steps"`` (the artist feet below on the restored
  body, without settling).
* **Artist scenes**, ``artist_feet = "steps"``: the body's local rotations are the restored
  ones blended (slerp per joint) with the first pose by the *activity envelope* ``a(t)``:
  ``r(t) = smoothstep(max(hip speed / 0.45 m/s, rod turn rate / 0.9 rad/s))`` held as
  ``a(t) = max_j r(t − j)·(1 − smoothstep(j / settle))`` — 1 while the pendulum moves, back
  to 0 over ``settle_s`` after it stops, so the body settles into the person's own
  standing pose (arms hanging, trunk upright) and stands still; a person whose pendulum
  never moves keeps the first pose exactly (the feet's reaction uses the same envelope at
  a third of those speeds). The root follows the pendulum's hip (its height blended by ``a``
  between the pendulum's and the standing height, and lowered where a long step needs it;
  its yaw turned by as little as keeps the planned feet in their lateral order, so a long
  stride never crosses the legs); the feet are planned by ``steps.plan_feet``
  (capture-point and reach steps, then a settling step that puts each foot under the hip
  at the person's own stance width) and reached by analytic two-bone IK
  (``foot_contact.solve_leg``: bone lengths exact), knees bending the way they bend in the
  first pose (plus the pelvis's forward axis) and, while the person moves, never snapped
  straight (``_soft_reach``: a straight knee moves centimetres for a millimetre).
  ``"cleanup"`` is the former behaviour (restored body with the activity blend, then
  ``clean_motion``).

Units: m, s, rad; world +z up; the model's frames are 60 Hz.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, wait
from typing import NamedTuple

import numpy as np

from ..bvh import Motion
from ..errors import LDPError
from ..kinematics import forward_kinematics
from ..physics.mapping import pendulum_to_hip, rod_direction
from ..rotations import interpolate_rotations
from ..skeleton import FPS, HIP
from .foot_contact import LEGS, FootContactConfig, clean_motion, solve_leg
from .restoration import Restorer, latent_variation
from .steps import FootPlan, StepConfig, plan_feet, smoothstep

#: Pendulum speeds at which the restored body moves fully: hip speed m/s, rod turn rate rad/s.
ACTIVE_SPEED = 0.15
ACTIVE_TURN_RATE = 0.3
#: The body's blend with the restored motion saturates at this multiple of those speeds: a
#: person nudged to a few cm/s takes little of the restoration's drift (the restored arms
#: wander 5-15 cm even at rest), and a slightly different nudge changes the arms little.
BODY_SPEED_SCALE = 3.0
FEET = ("steps", "cleanup")


@dataclasses.dataclass(frozen=True)
class BodyConfig:
    """Settings of the body stage (module docstring).

    feet: run the foot stage at all (``--no-foot-contact`` turns it off: the restored feet,
    and in artist scenes the activity blend only); artist_feet / protocol_feet: ``"steps"``
    or ``"cleanup"`` per regime; settle_s: s over which the body settles once the pendulum
    is at rest; group: most people restored in one batch (one network call per group and
    frame; large enough for full speed, small enough for small copies at 10,000 people).
    """

    feet: bool = True
    artist_feet: str = "steps"
    protocol_feet: str = "cleanup"
    settle_s: float = 0.8
    steps: StepConfig = StepConfig()
    cleanup: FootContactConfig = FootContactConfig()
    #: Cleanup of artist scenes: the IK may stretch a leg fully (0.999 bends a straight
    #: standing leg by ~1 cm, so bystanders' knees would move).
    artist_cleanup: FootContactConfig = FootContactConfig(max_reach=1.0)
    group: int = 1024

    def __post_init__(self) -> None:
        for name in ("artist_feet", "protocol_feet"):
            if getattr(self, name) not in FEET:
                raise LDPError(f"BodyConfig.{name}: expected one of {FEET}, "
                               f"got {getattr(self, name)!r}")  # fmt: skip
        if not self.settle_s > 0.0:
            raise LDPError(f"BodyConfig.settle_s: expected > 0 s, got {self.settle_s!r}")
        if isinstance(self.group, bool) or not isinstance(self.group, int) or self.group < 1:
            raise LDPError(f"BodyConfig.group: expected an integer >= 1, got {self.group!r}")


class BodyInput(NamedTuple):
    """One person's input to the body stage.

    first: the person (frame 0 = the first pose; offsets = their bones); q: ``(S+1, 4)`` IPM
    states ``[x, y, θ, φ]`` per 60 Hz step in world axes (m, rad); rod: ``(S+1,)`` rod
    length m; cart_height: m; protocol: dataset protocol (True) or artist scene; fps and
    frames: the output's rate and length (frame k at k / fps s); frames None = S+1 at 60 Hz.
    """

    first: Motion
    q: np.ndarray
    rod: np.ndarray
    cart_height: float
    protocol: bool
    fps: int = FPS
    frames: int | None = None
    #: A sampled variation of the body (``restoration.latent_variation``): ``(seed, key)``
    #: with the scene's seed ≠ 0 and the person's name; None = the samplers' own codes.
    variation: tuple[int, str] | None = None


#: Standard deviation of a variation's latent offsets (the prior's N(0, I) units).
VARIATION_SCALE = 0.5
#: A pendulum counts as moved once a coordinate leaves its first value by this much (m, rad).
STILL_TOLERANCE = 1e-9


def first_move(q: np.ndarray, rod: np.ndarray) -> int:
    """The last step before the pendulum first moves: ``(T, 4)`` q, ``(T,)`` rod → s with
    q[:s+1] == q[0] (within ``STILL_TOLERANCE``); T − 1 if it never moves."""
    moved = (np.abs(q - q[:1]).max(axis=1) > STILL_TOLERANCE) | (
        np.abs(rod - rod[:1]) > STILL_TOLERANCE
    )
    hits = np.flatnonzero(moved)
    return int(hits[0]) - 1 if len(hits) else len(q) - 1


def moving(q: np.ndarray, rod: np.ndarray) -> np.ndarray:
    """Whose pendulum moves at all (``first_move`` before the last step): ``(N, T, 4)`` q,
    ``(N, T)`` rod → ``(N,)`` bool."""
    q, rod = np.asarray(q), np.asarray(rod)
    if q.shape[1] == 0:
        return np.zeros(len(q), bool)
    turned = np.abs(q - q[:, :1]).max(axis=(1, 2)) > STILL_TOLERANCE
    return turned | (np.abs(rod - rod[:, :1]).max(axis=1) > STILL_TOLERANCE)


def activity(
    q: np.ndarray, rod: np.ndarray, cart_height: np.ndarray, scale: float = 1.0
) -> np.ndarray:
    """How much the pendulum moves, ``(N, T)`` in [0, 1] (0 on frame 0): ``smoothstep`` of
    ``max(hip speed / 0.15 m/s, rod turn rate / 0.3 rad/s)`` (both speeds × ``scale``;
    rotation invariant). q: ``(N, T, 4)`` world, rod: ``(N, T)`` m, cart_height: ``(N,)``
    m."""
    return activities(q, rod, cart_height, (scale,))[0]


def activities(q: np.ndarray, rod: np.ndarray, cart_height: np.ndarray, scales) -> list:
    """``activity`` at each of ``scales``, the pendulums' speeds computed once and only for
    the people whose pendulum moves (a still one's activity is 0): the same bits."""
    rates = [np.zeros(q.shape[:2]) for _ in scales]
    moved = np.flatnonzero(np.any(q != q[:, :1], axis=(1, 2)) | np.any(rod != rod[:, :1], axis=1))
    if q.shape[1] > 1 and moved.size:
        q_m, rod_m = q[moved], rod[moved]
        hip = pendulum_to_hip(q_m, rod_m, np.asarray(cart_height)[moved, None])
        d = rod_direction(q_m[..., 2], q_m[..., 3])
        speed = np.linalg.norm(np.diff(hip, axis=1), axis=-1) * FPS
        turn = np.linalg.norm(np.diff(d, axis=1), axis=-1) * FPS
        for rate, scale in zip(rates, scales, strict=True):
            rate[moved, 1:] = np.maximum(speed / (scale * ACTIVE_SPEED),
                                         turn / (scale * ACTIVE_TURN_RATE))  # fmt: skip
    return [smoothstep(rate) for rate in rates]


def envelope(rate: np.ndarray, settle_frames: int) -> np.ndarray:
    """``a(t) = max_{0≤j≤W} r(t − j)·(1 − smoothstep(j / W))`` of ``rate`` ``(N, T)``, W =
    ``settle_frames``: follows a rise at once and falls back to 0 smoothly over W frames."""
    out = rate.copy()
    width = max(int(settle_frames), 1)
    for j in range(1, width + 1):
        k = 1.0 - float(smoothstep(j / width))
        if k <= 0.0:
            break
        np.maximum(out[:, j:], rate[:, :-j] * k, out=out[:, j:])
    return out


class BodyStage:
    """Restoration, feet, settling and resampling of many people (module docstring).

    restorer: the restoration networks; config: ``BodyConfig``; threads: worker threads
    for groups of people (the output does not depend on it).
    """

    def __init__(self, restorer: Restorer, config: BodyConfig | None = None, threads: int = 1):
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise LDPError(f"threads must be an integer >= 1, got {threads!r}")
        self.restorer = restorer
        self.config = config or BodyConfig()
        self.threads = threads

    def run(
        self, people: Sequence[BodyInput], progress: Callable[[float], object] | None = None
    ) -> list[Motion]:
        """One ``Motion`` per ``BodyInput`` (same order). ``progress(fraction)`` is called
        from the calling thread after every restored frame of a group and every person's
        feet (one thread) or every 0.2 s (several); an exception it raises stops the stage
        and propagates."""
        people = list(people)
        if not people:
            return []
        size = min(self.config.group, -(-len(people) // self.threads))
        groups = [list(range(a, min(a + size, len(people)))) for a in range(0, len(people), size)]
        frames = max(len(p.q) for p in people)
        # Work units: a restored frame of one person, and the feet of one person (about a
        # quarter of their restoration).
        total = float(len(people) * (frames + _feet_units(frames)))
        done = [0]
        lock, stop = threading.Lock(), threading.Event()
        inline = self.threads == 1 or len(groups) == 1

        def tick(count: int) -> None:
            if stop.is_set():
                raise _Stopped
            with lock:
                done[0] += count
            if inline and progress is not None:
                progress(min(done[0] / total, 1.0))

        out: list[Motion | None] = [None] * len(people)
        if inline:
            results = [self._group([people[i] for i in g], frames, tick) for g in groups]
        else:
            with ThreadPoolExecutor(self.threads) as pool:
                futures = [pool.submit(self._group, [people[i] for i in g], frames, tick)
                           for g in groups]  # fmt: skip
                pending = set(futures)
                try:
                    while pending:
                        _, pending = wait(pending, timeout=0.2)
                        if progress is not None:
                            progress(min(done[0] / total, 1.0))
                except BaseException:
                    stop.set()
                    raise
                results = [f.result() for f in futures]
        for g, result in zip(groups, results, strict=True):
            for i, motion in zip(g, result, strict=True):
                out[i] = motion
        return out  # type: ignore[return-value]

    def _group(self, group: list[BodyInput], frames: int, tick) -> list[Motion]:
        q = np.stack([_hold(p.q, frames) for p in group])
        rod = np.stack([_hold(p.rod, frames) for p in group])
        height = np.array([float(p.cart_height) for p in group])
        restored = self._restore(group, q, rod, height, tick)
        width = round(self.config.settle_s * FPS)
        feet, body = activities(q, rod, height, (1.0, BODY_SPEED_SCALE))
        settle = envelope(feet, width)  # the feet's reaction
        blend = envelope(body, width)  # the body's
        result = []
        for j, (person, motion) in enumerate(zip(group, restored, strict=True)):
            steps = len(person.q)
            motion = _trim(motion, steps)
            result.append(self._person(person, motion, q[j, :steps], rod[j, :steps],
                                       settle[j, :steps], blend[j, :steps]))  # fmt: skip
            tick(_feet_units(frames))
        return result

    def _restore(self, group: list[BodyInput], q, rod, height, tick) -> list[Motion]:
        """The restoration of a group. In artist scenes each person's restoration starts at
        the step before their pendulum first moves (frames before: the first pose): a shot
        that starts earlier, with people standing still first, gives the same bodies, and
        a person whose pendulum never moves is not restored at all (the first pose)."""
        frames = q.shape[1]
        start = np.array([0 if p.protocol else first_move(q[j], rod[j])
                          for j, p in enumerate(group)])  # fmt: skip
        movers = np.flatnonzero(start < frames - 1)
        out = [_still(p.first, frames) for p in group]
        if len(movers) == 0:
            tick(len(group) * frames)
            return out
        span = frames - int(start[movers].min())  # frames the batch restores
        idx = np.minimum(start[movers, None] + np.arange(span)[None], frames - 1)
        rows = movers[:, None]
        offsets = None
        varied = [k for k, j in enumerate(movers) if group[j].variation is not None]
        if varied:
            sizes = self.restorer.latent_sizes
            offsets = [np.zeros((len(movers), max(span - 1, 0), z)) for z in sizes]
            drawn = latent_variation([group[movers[k]].variation for k in varied], span - 1,
                                     sizes, VARIATION_SCALE)  # fmt: skip
            for part, values in zip(offsets, drawn, strict=True):
                part[varied] = values
        motions = self.restorer.restore([group[j].first for j in movers], q[rows, idx],
                                        rod[rows, idx], height[movers],
                                        on_frame=lambda t: tick(len(group)),
                                        latent_offsets=offsets)  # fmt: skip
        tick(len(group) * (frames - span + 1))  # frame 0 and the frames nobody restores
        for j, motion in zip(movers, motions, strict=True):
            # Frame t of the shot is restored frame t − s (frames before: the first pose).
            pick = np.clip(np.arange(frames) - int(start[j]), 0, span - 1)
            out[j] = Motion(motion.offsets, motion.root_positions[pick],
                            motion.rotations[pick], frame_time=motion.frame_time)  # fmt: skip
        return out

    def _person(self, person: BodyInput, restored: Motion, q, rod, settle, blend) -> Motion:
        cfg = self.config
        feet = cfg.protocol_feet if person.protocol else cfg.artist_feet
        if person.protocol:
            if not cfg.feet:
                motion = restored
            elif feet == "cleanup":
                motion = clean_motion(restored, cfg.cleanup)
            else:
                motion = place_feet(restored, restored, q, rod, person.cart_height,
                                    np.ones(len(q)), cfg.steps, stand=False)  # fmt: skip
        else:
            body = settle_body(person.first, restored, q, rod, person.cart_height, blend)
            if not cfg.feet:
                motion = body
            elif feet == "cleanup":
                motion = clean_motion(body, cfg.artist_cleanup)
            else:
                motion = place_feet(person.first, body, q, rod, person.cart_height, settle,
                                    cfg.steps)  # fmt: skip
        frames = person.frames if person.frames is not None else motion.num_frames
        return resample(motion, person.fps, frames)


def _feet_units(frames: int) -> int:
    return max(1, frames // 4)


class _Stopped(Exception):
    """A worker stops because the progress callback raised in the calling thread."""


def settle_body(first: Motion, restored: Motion, q, rod, cart_height, weight) -> Motion:
    """The restored motion blended with the first pose by ``weight`` ``(T,)`` in [0, 1]:
    local rotations slerped per joint (1 = restored, 0 = the first pose), the root at the
    pendulum's hip path moved from the first pose's root (its height change scaled by
    ``weight``, so a settled person stands at their standing height). Exact first pose
    wherever the weight is 0 and the pendulum has not moved."""
    frames = restored.num_frames
    rot = restored.rotations.copy()
    rot[weight == 0.0] = first.rotations[0]
    mid = np.flatnonzero((weight > 0.0) & (weight < 1.0))  # only these need a slerp
    if mid.size:
        w = np.broadcast_to(weight[mid, None], (mid.size, rot.shape[1]))
        rot0 = np.broadcast_to(first.rotations[0], (mid.size, *rot.shape[1:]))
        rot[mid] = interpolate_rotations(rot0, restored.rotations[mid], w)
    hip = pendulum_to_hip(q, rod, cart_height)
    moved = hip - hip[:1]
    moved[:, 2] *= weight
    root = first.root_positions[0] + moved
    return Motion(first.offsets, root[:frames], rot, frame_time=restored.frame_time)


def place_feet(
    first: Motion, body: Motion, q, rod, cart_height, weight, cfg: StepConfig, stand=True
) -> Motion:
    """``body`` with its legs reaching the feet planned by ``steps.plan_feet``: the root
    lowered smoothly where a planned foot is out of the leg's reach (at most
    ``cfg.max_drop_m``), then two-bone IK per leg with the knee bending as in the first
    pose of ``first``. Frames whose feet already are where planned stay bit-identical.
    ``stand``: the activity ``weight`` ``(T,)`` drives the planner's reaction time (False:
    the dataset protocol, weight 1)."""
    if stand and not np.any(weight > 0.0):  # never moves: the first pose, feet where they are
        return body
    pos, glob = _lower_body(body.offsets, body.root_positions, body.rotations)
    first_pos = forward_kinematics(first.offsets, first.root_positions[:1], first.rotations[:1])[0]
    legs = np.array([np.linalg.norm(body.offsets[k]) + np.linalg.norm(body.offsets[k + 1])
                     for k in (15, 19)])  # fmt: skip
    plan = plan_feet(pos[:, HIP], rod, first_pos, legs, weight if stand else np.ones(len(q)), cfg)
    rot = body.rotations.copy()
    if stand and _square_pelvis(rot, pos, plan, cfg.min_gap_m / 2.0):
        pos, glob = _lower_body(body.offsets, body.root_positions, rot)
    # Once the person has moved, a leg stretches at most to ``cfg.reach`` of its length,
    # less if it is bent more in the first pose: the hip drops a little rather than a knee
    # locking straight (near full stretch a knee moves centimetres for a millimetre of the
    # hip: a 1 % stronger push moved a standing knee by 1.3 cm). Before that, as far as in
    # the first pose (frame 0 is the person's own pose, straight legs included).
    stand_reach = np.linalg.norm(first_pos[[16, 20]] - first_pos[[14, 18]], axis=-1)
    limit = np.minimum(cfg.reach * legs, stand_reach)
    reach = stand_reach + _has_moved(weight)[:, None] * (limit - stand_reach)  # (T, 2)
    drop = _hip_drop(pos, plan, reach, cfg)
    root = body.root_positions.copy()
    root[:, 2] -= drop
    pos = pos.copy()
    pos[..., 2] -= drop[:, None]
    turn = glob[:, HIP] @ glob[:1, HIP].swapaxes(-1, -2)  # the pelvis's turn since frame 0
    unlock = _unlock(weight) if stand else None
    for foot, leg in enumerate(LEGS):
        hip_j, knee_j, ankle_j, toe_j = leg
        ankle_t = _heel_rise(plan.ankles[:, foot], plan.toes[:, foot], pos[:, hip_j],
                             reach[:, foot], cfg.max_heel_m)  # fmt: skip
        if stand:  # while moving, a leg is never snapped straight (``_unlock``)
            soft = _soft_reach(ankle_t, pos[:, hip_j], legs[foot])
            ankle_t = ankle_t + unlock[:, None] * (soft - ankle_t)
        toe_t = plan.toes[:, foot]
        off = np.maximum(
            np.abs(pos[:, ankle_j] - ankle_t).max(-1), np.abs(pos[:, toe_j] - toe_t).max(-1)
        )
        idx = np.flatnonzero(off > 1e-12)
        if idx.size == 0:
            continue
        bend = (turn[idx] @ _knee_direction(first_pos, leg)[:, None])[..., 0]
        pole = pos[idx, hip_j] + 0.5 * bend
        thigh = float(np.linalg.norm(body.offsets[knee_j]))
        shin = float(np.linalg.norm(body.offsets[ankle_j]))
        solve_leg(rot, pos, glob, leg, idx, ankle_t[idx], toe_t[idx], pole, thigh, shin, 1.0)
    return Motion(body.offsets, root, rot, frame_time=body.frame_time)


#: Fraction of a leg's length from which its stretch saturates (``_soft_reach``).
SOFT_REACH = 0.94


#: s over which straight knees unlock once a person moves (``_unlock``).
UNLOCK_S = 0.25


def _has_moved(weight: np.ndarray) -> np.ndarray:
    """``(T,)`` in [0, 1], never decreasing: 0 until the activity ``weight`` ``(T,)`` after
    frame 0 first adds up, 1 once it has added up to ``UNLOCK_S`` of full motion."""
    moved = np.cumsum(weight) - weight[0]
    return smoothstep(moved / (UNLOCK_S * FPS))


def _unlock(weight: np.ndarray) -> np.ndarray:
    """How much ``(T,)`` of ``_soft_reach`` applies: the activity ``weight`` ``(T,)``
    averaged over the last ``UNLOCK_S`` (a knee unlocks over a quarter second, not at the
    frame the motion starts), squared (a straight knee bends by √(shortening), so it then
    bends in proportion to the weight)."""
    width = max(round(UNLOCK_S * FPS), 1)
    total = np.cumsum(np.concatenate([np.zeros(width), weight]))
    mean = (total[width:] - total[:-width]) / width
    return mean**2


def _soft_reach(ankle: np.ndarray, hip: np.ndarray, leg: float) -> np.ndarray:
    """Ankle targets ``(T, 3)`` pulled towards the hip joint ``(T, 3)`` where the leg
    (``leg`` m, thigh + shin) would be nearly straight: hip–ankle distances ``d`` beyond
    ``s = SOFT_REACH · leg`` become ``s + (leg − s)·tanh((d − s) / (leg − s))``, so the
    knee never snaps straight (near full stretch a knee moves centimetres for a millimetre
    of the ankle)."""
    start = SOFT_REACH * leg
    width = leg - start
    rel = ankle - hip
    dist = np.linalg.norm(rel, axis=-1)
    far = dist > start
    if not np.any(far):
        return ankle
    out = ankle.copy()
    soft = start + width * np.tanh((dist[far] - start) / width)
    out[far] = hip[far] + rel[far] * (soft / dist[far])[:, None]
    return out


def _knee_direction(first_pos: np.ndarray, leg) -> np.ndarray:
    """Unit direction ``(3,)`` a knee bends towards: its first pose's offset from the
    hip → ankle line plus 3 cm of the pelvis's forward axis (a straight standing leg's
    knee still bends forwards; the sum is never parallel to the leg, so the bending plane
    turns smoothly however the leg swings)."""
    hip_j, knee_j, ankle_j, _ = leg
    axis = first_pos[ankle_j] - first_pos[hip_j]
    axis = axis / max(float(np.linalg.norm(axis)), 1e-9)
    knee = first_pos[knee_j] - first_pos[hip_j]
    knee = knee - (knee @ axis) * axis
    side = first_pos[18] - first_pos[14]
    forward = np.array([side[1], -side[0], 0.0])
    forward /= max(float(np.linalg.norm(forward)), 1e-9)
    out = knee + 0.03 * forward
    return out / max(float(np.linalg.norm(out)), 1e-9)


def _square_pelvis(rot: np.ndarray, pos: np.ndarray, plan: FootPlan, margin: float) -> bool:
    """Turn the root rotations ``rot`` ``(T, 22, 3, 3)`` (in place) about the vertical by
    as little as keeps the planned feet in their lateral order seen from the pelvis (the
    left foot's midpoint at least ``margin`` m left of the right one's along the hip
    joints' 14 → 18 axis of ``pos`` ``(T, 22, 3)``): a restored pelvis that turns against
    a long stride would cross the legs. A clamp of the yaw (continuous in the feet and
    the pose); frames that need no turn are untouched. Returns whether any frame turned."""
    mid = 0.5 * (plan.ankles + plan.toes)[..., :2]  # (T, 2, 2)
    d = mid[:, 1] - mid[:, 0]
    size = np.linalg.norm(d, axis=-1)
    axis = pos[:, 18, :2] - pos[:, 14, :2]
    lam = np.arctan2(axis[:, 1], axis[:, 0])
    beta = np.arctan2(d[:, 1], d[:, 0])
    half = np.arccos(np.clip(margin / np.maximum(size, 1e-9), 0.0, 1.0))
    off = (lam - beta + np.pi) % (2.0 * np.pi) - np.pi
    turn = np.clip(off, -half, half) - off
    idx = np.flatnonzero(np.abs(turn) > 1e-9)
    if idx.size == 0:
        return False
    c, s = np.cos(turn[idx]), np.sin(turn[idx])
    rz = np.zeros((idx.size, 3, 3))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1.0
    rot[idx, HIP] = rz @ rot[idx, HIP]
    return True


def _lower_body(offsets: np.ndarray, root: np.ndarray, rot: np.ndarray):
    """Forward kinematics of the root and the legs only: positions ``(T, 22, 3)`` and global
    rotations ``(T, 22, 3, 3)`` of joints 0 and 14–21 (the other joints' entries are 0)."""
    pos = np.zeros(root.shape[:1] + (22, 3))
    glob = np.zeros(root.shape[:1] + (22, 3, 3))
    glob[:, HIP] = rot[:, HIP]
    pos[:, HIP] = root + offsets[HIP]
    for leg in LEGS:
        parent = HIP
        for j in leg:
            glob[:, j] = glob[:, parent] @ rot[:, j]
            pos[:, j] = pos[:, parent] + glob[:, parent] @ offsets[j]
            parent = j
    return pos, glob


def _hip_drop(pos: np.ndarray, plan: FootPlan, reach: np.ndarray, cfg: StepConfig) -> np.ndarray:
    """How far ``(T,)`` m to lower the root so that both legs (``reach`` ``(T, 2)`` m) reach
    their planned ankles with the heel raised by up to ``cfg.max_heel_m``: a smooth envelope
    (rises 0.25 s ahead of the need, falls 0.25 s after), at most ``cfg.max_drop_m``."""
    need = np.zeros(len(pos))
    for foot, (hip_j, *_rest) in enumerate(LEGS):
        ankle = plan.ankles[:, foot]
        flat = np.linalg.norm(ankle[:, :2] - pos[:, hip_j, :2], axis=-1)
        room = np.sqrt(np.maximum(reach[:, foot] ** 2 - flat**2, (0.3 * reach[:, foot]) ** 2))
        need = np.maximum(need, pos[:, hip_j, 2] - ankle[:, 2] - cfg.max_heel_m - room)
    need = np.clip(need, 0.0, cfg.max_drop_m)
    if not np.any(need > 0.0):
        return need
    width = round(0.25 * FPS)
    out = need.copy()
    for j in range(1, width + 1):
        k = 1.0 - float(smoothstep(j / width))
        np.maximum(out[j:], need[:-j] * k, out=out[j:])
        np.maximum(out[:-j], need[j:] * k, out=out[:-j])
    out[0] = 0.0
    return out


def _heel_rise(ankle: np.ndarray, toe: np.ndarray, hip: np.ndarray, reach, most: float):
    """Ankle targets ``(T, 3)`` pivoted up about the toe (heel off the floor, toe planted)
    where the hip joint ``(T, 3)`` is out of the leg's ``reach`` (m, ``(T,)``), the ankle
    raised by at most ``most`` m; unchanged where the leg reaches (bisection on the pivot
    angle)."""
    reach = np.broadcast_to(np.asarray(reach, dtype=np.float64), ankle.shape[:1])
    far = np.linalg.norm(ankle - hip, axis=-1) > reach
    if not np.any(far):
        return ankle
    rel = ankle[far] - toe[far]  # toe → ankle, turned about the foot's lateral axis
    flat = np.linalg.norm(rel[:, :2], axis=-1)
    back = rel[:, :2] / np.maximum(flat, 1e-9)[:, None]
    radius = np.hypot(flat, rel[:, 2])
    start = np.arctan2(rel[:, 2], flat)
    top = np.arcsin(np.clip((rel[:, 2] + most) / np.maximum(radius, 1e-9), -1.0, 1.0))

    def place(angle):
        out = toe[far].copy()
        out[:, :2] += back * (radius * np.cos(angle))[:, None]
        out[:, 2] += radius * np.sin(angle)
        return out

    lo, hi = start.copy(), np.maximum(top, start)
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        ok = np.linalg.norm(place(mid) - hip[far], axis=-1) <= reach[far]
        hi, lo = np.where(ok, mid, hi), np.where(ok, lo, mid)
    result = ankle.copy()
    result[far] = place(hi)
    return result


def _still(first: Motion, frames: int) -> Motion:
    """The first frame of ``first`` held for ``frames`` frames."""
    return Motion(first.offsets, np.repeat(first.root_positions[:1], frames, axis=0),
                  np.repeat(first.rotations[:1], frames, axis=0),
                  frame_time=first.frame_time)  # fmt: skip


def _hold(x: np.ndarray, frames: int) -> np.ndarray:
    """A per-step series (T, ...) held at its last value up to ``frames``."""
    if x.shape[0] >= frames:
        return x
    return np.concatenate([x, np.repeat(x[-1:], frames - x.shape[0], axis=0)])


def _trim(motion: Motion, frames: int) -> Motion:
    if motion.num_frames == frames:
        return motion
    return Motion(motion.offsets, motion.root_positions[:frames], motion.rotations[:frames],
                  frame_time=motion.frame_time)  # fmt: skip


def resample(motion: Motion, fps: int, frames: int) -> Motion:
    """A 60 Hz motion sampled at ``fps`` for ``frames`` frames (frame k at k / fps s; root
    positions interpolated linearly, rotations spherically)."""
    pos = np.arange(frames) * FPS / fps
    lo = np.floor(pos + 1e-9).astype(int)
    lo = np.clip(lo, 0, motion.num_frames - 1)
    hi = np.clip(lo + 1, 0, motion.num_frames - 1)
    w = np.clip(pos - lo, 0.0, 1.0)
    exact = w < 1e-9
    root = np.where(exact[:, None], motion.root_positions[lo],
                    (1 - w[:, None]) * motion.root_positions[lo] + w[:, None] * motion.root_positions[hi])  # fmt: skip # noqa: E501
    rot = motion.rotations[lo].copy()
    if not exact.all():
        idx = np.flatnonzero(~exact)
        rot[idx] = interpolate_rotations(
            motion.rotations[lo[idx]],
            motion.rotations[hi[idx]],
            np.broadcast_to(w[idx, None], (idx.size, rot.shape[1])),
        )
    return Motion(motion.offsets, root, rot, frame_time=1.0 / fps)
