"""Recovery steps and the natural end of the body stage (issue 14, items 2–4): the planner
on synthetic hip paths, and 6 s shots of the shipped models measured with
``ldp_core.realism`` (the definitions of steps, hops, crossing, standing pose)."""

import math

import numpy as np
import pytest

from ldp_core import plausibility as pl
from ldp_core import realism
from ldp_core.predict import ScenePredictor
from ldp_core.runtime.body_stage import BodyConfig, envelope
from ldp_core.runtime.steps import StepConfig, plan_feet
from ldp_core.scene import load_scene
from ldp_core.skeleton import FPS

#: A strong push from the artist tests (N·s over 0.2 s at 1.3 m): several steps.
IMPULSE = 60.0


@pytest.fixture(scope="module")
def predictor():
    return ScenePredictor()


def _first_pose() -> np.ndarray:
    """A standing pose facing +x: hip 1 m up, hip joints ±9 cm, ankles ±7 cm, toes ahead."""
    pos = np.zeros((22, 3))
    pos[0] = [0.0, 0.0, 1.0]
    for hip, side in ((14, -1.0), (18, 1.0)):
        pos[hip] = [0.0, 0.09 * side, 0.92]
        pos[hip + 1] = [0.02, 0.08 * side, 0.50]
        pos[hip + 2] = [0.0, 0.07 * side, 0.09]
        pos[hip + 3] = [0.16, 0.07 * side, 0.02]
    return pos


def _push_path(direction_deg: float, travel: float = 0.5, frames: int = 240):
    """A hip path that accelerates along ``direction_deg`` and comes to rest (smooth)."""
    t = np.arange(frames) / FPS
    s = travel * (1.0 - np.exp(-((t / 0.5) ** 2)))
    u = np.array([math.cos(math.radians(direction_deg)), math.sin(math.radians(direction_deg))])
    hip = np.repeat(_first_pose()[:1], frames, axis=0)
    hip[:, :2] += s[:, None] * u
    speed = np.linalg.norm(np.gradient(hip[:, :2], 1 / FPS, axis=0), axis=-1)
    return hip, np.clip(speed / 0.15, 0.0, 1.0)


@pytest.mark.parametrize("direction", [0.0, 90.0, -90.0, 180.0])
def test_the_planner_steps_along_the_push_with_the_right_foot_and_settles(direction):
    hip, act = _push_path(direction)
    plan = plan_feet(hip, np.full(len(hip), 0.9), _first_pose(), np.array([0.83, 0.83]), act)
    balance = [s for s in plan.steps if s.kind == "balance"]
    assert balance, "a 0.5 m stagger needs a recovery step"
    first = balance[0]
    if direction == 90.0:  # towards the left: the left leg side-steps first
        assert first.foot == 1
    if direction == -90.0:
        assert first.foot == 0
    azimuth = math.degrees(math.atan2(*(first.end - first.start)[::-1]))
    assert pl.angle_error(azimuth, direction) < 30.0
    cfg = StepConfig()
    for s in plan.steps:
        assert cfg.swing_s - 1e-9 <= s.t1 - s.t0 <= cfg.max_swing_s + 1e-9
    left_axis = np.array([0.0, 1.0])
    gap = (plan.ankles[:, 1, :2] - plan.ankles[:, 0, :2]) @ left_axis
    assert gap.min() > 0.09, "never across the other foot's lateral line"
    assert plan.ankles[:, :, 2].min() >= _first_pose()[16, 2] - 1e-12, "never under the floor"
    offset = plan.ankles[-1, :, :2] - hip[-1, :2] - _first_pose()[[16, 20], :2]
    u = np.array([math.cos(math.radians(direction)), math.sin(math.radians(direction))])
    along = offset @ u  # a foot may stay up to ahead_m ahead (a catch step is not taken back)
    across = np.linalg.norm(offset - along[:, None] * u, axis=-1)
    assert np.all(across < cfg.home_m + 1e-9), "feet under the hips"
    ahead = cfg.ahead_m + cfg.home_m + cfg.home_ramp_m  # beyond it a settling step is full
    assert np.all((along > -cfg.home_m - 1e-9) & (along < ahead))
    if abs(direction) == 90.0:  # a side-step is taken back to the own stance width
        assert np.all(np.abs(along) < cfg.home_m + 1e-9), along


def test_a_fast_stagger_takes_quick_strides_before_the_stance_leg_is_left_behind():
    """0.8 m of travel at up to 1.4 m/s (a strong push of the learned reaction): the swing
    shortens with the speed, so that no planted foot is left out of reach (the former
    0.5 s swings left it 1.1 m from its hip joint: the IK dragged it off the floor)."""
    hip, act = _push_path(0.0, travel=0.8)
    first = _first_pose()
    plan = plan_feet(hip, np.full(len(hip), 0.9), first, np.array([0.83, 0.83]), act)
    balance = [s for s in plan.steps if s.kind == "balance"]
    assert len(balance) >= 2, "a multi-stride stagger"
    assert all(0.2 <= s.t1 - s.t0 <= 0.35 for s in balance), [s.t1 - s.t0 for s in balance]
    assert np.median([np.linalg.norm(s.end - s.start) for s in balance]) > 0.5
    frames = np.arange(len(hip)) / FPS
    for foot, hip_joint in ((0, 14), (1, 18)):
        planted = np.ones(len(hip), bool)
        for s in plan.steps:
            if s.foot == foot:
                planted &= ~((frames > s.t0) & (frames < s.t1))
        joint = hip + (first[hip_joint] - first[0])
        reach = np.linalg.norm(plan.ankles[:, foot] - joint, axis=-1)[planted]
        assert reach.max() < 0.95, "a planted foot within reach (leg 0.83 m, hip drop, heel)"


def test_a_wide_first_stance_settles_at_most_030_m_wide():
    first = _first_pose()
    first[[16, 17], 1] -= 0.13  # ankles 0.40 m apart
    first[[20, 21], 1] += 0.13
    hip, act = _push_path(0.0)
    plan = plan_feet(hip, np.full(len(hip), 0.9), first, np.array([0.86, 0.86]), act)
    assert plan.steps
    apart = np.linalg.norm(plan.ankles[-1, 1, :2] - plan.ankles[-1, 0, :2])
    assert apart <= StepConfig().max_stance_m + StepConfig().home_m


def test_a_planted_foot_never_moves():
    hip, act = _push_path(0.0, travel=0.8)
    plan = plan_feet(hip, np.full(len(hip), 0.9), _first_pose(), np.array([0.83, 0.83]), act)
    for foot in (0, 1):
        swinging = np.zeros(len(hip), bool)
        for s in plan.steps:
            if s.foot == foot:
                swinging[int(s.t0 * FPS) : int(math.ceil(s.t1 * FPS)) + 1] = True
        still = np.flatnonzero(~swinging)
        moves = np.linalg.norm(np.diff(plan.ankles[still, foot], axis=0), axis=-1)
        jumps = np.diff(still) > 1  # frames on both sides of a swing are not neighbours
        assert moves[~jumps].max(initial=0.0) < 1e-12, "no skating"


def test_the_settling_envelope_is_smooth_and_ends():
    rate = np.zeros((1, 200))
    rate[0, 20:60] = np.linspace(0.0, 1.0, 40)
    env = envelope(rate, 48)
    assert np.all(env >= rate) and env[0, 59] == pytest.approx(1.0, abs=0.03)
    assert np.all(env[0, 60 + 48 :] == 0.0), "settled within the settle time"
    assert np.abs(np.diff(env[0])).max() < 0.05, "no jump"
    with pytest.raises(Exception, match="artist_feet"):
        BodyConfig(artist_feet="hop")


@pytest.mark.parametrize("direction", [0.0, 90.0, 180.0])
def test_a_strong_push_gives_human_steps_and_a_natural_end(predictor, direction):
    pred = predictor.predict(load_scene(pl.single_push_scene(IMPULSE, direction_deg=direction)))
    pos = pred.positions("p")
    steps = realism.detect_steps(pos, pred.scene.fps)
    assert steps, "a strong push makes the person step"
    swings = [s.swing_s for s in steps]
    assert min(swings) >= 0.2 and np.median(swings) >= 0.25
    assert not any(s.hop for s in steps), "no steps in place"
    assert realism.lateral_separation(pos).min() > 0.0, "legs never cross"
    assert realism.lowest_foot_height(pos) > -realism.FLOOR_M, "no foot under the floor"
    first = steps[0]
    assert pl.angle_error(first.direction_deg, direction) < 45.0, "the first step follows the push"
    end = realism.standing_pose(pos)
    assert end["natural"], end
    tail = pos[-30:]  # at rest the body stays still
    assert np.abs(tail - tail[-1]).max() < 1e-3


def test_bystanders_half_a_metre_away_keep_their_first_pose(predictor):
    scene = pl.single_push_scene(IMPULSE, direction_deg=90.0, frames=240)
    scene["people"] += [pl._person("b0", -0.6, 0.0), pl._person("b1", 0.55, -0.4, heading=30.0)]
    pred = predictor.predict(load_scene(scene))
    for name in ("b0", "b1"):
        pos = pred.positions(name)
        assert np.abs(pos - pos[0]).max() < 3e-3, name
    assert pl.bystander_drift(pred, ["p"]) > 0.1


def test_a_one_percent_stronger_push_changes_the_motion_little_more_than_the_pendulum(predictor):
    """The body adds little to the pendulum's own change: a strong push's steps are fast
    (feet at up to ~8 m/s), so a millisecond of step timing moves a swinging foot by ~1 cm;
    no decision may flip (that would move a joint by a step's length, 10–100 cm)."""
    runs = [predictor.predict(load_scene(pl.single_push_scene(IMPULSE * k, frames=240)))
            for k in (1.0, 1.01)]  # fmt: skip
    a, b = runs[0].positions("p"), runs[1].positions("p")
    change = np.linalg.norm(b - a, axis=-1).max()
    hip = np.linalg.norm(b[:, 0] - a[:, 0], axis=-1).max()
    assert change <= 0.01 + 2.0 * hip, (change, hip)
