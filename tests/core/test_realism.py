"""ldp_core.realism: motion statistics on synthetic motions with known steps, and on the
FZJ Push training-split recordings (``data``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ldp_core import realism
from ldp_core.errors import SceneError
from ldp_core.kinematics import motion_positions
from ldp_core.scene import default_pose

FPS = 60
RIGHT, LEFT = realism.FEET["right"], realism.FEET["left"]


def standing(frames: int = 120) -> np.ndarray:
    """The built-in body standing still: (frames, 22, 3) m."""
    pose = motion_positions(default_pose())[0]
    return np.repeat(pose[None], frames, axis=0).copy()


def step_foot(pos, foot, start, landing, delta_xy, height=0.06, fps=FPS):
    """Move a foot (ankle + toe) at constant speed from frame ``start`` to ``landing`` by
    ``delta_xy`` m, lifted on a parabola ``height`` m high; it stays at the landing spot."""
    joints = list(realism.FEET[foot])
    n = landing - start
    for k in range(start, len(pos)):
        u = min(1.0, (k - start) / n)
        pos[k, joints, 0] = pos[0, joints, 0] + u * delta_xy[0]
        pos[k, joints, 1] = pos[0, joints, 1] + u * delta_xy[1]
        pos[k, joints, 2] = pos[0, joints, 2] + 4 * height * u * (1 - u)
    return pos


def test_a_forward_step_is_found_with_its_timing_length_and_direction():
    pos = step_foot(standing(), "right", 30, 54, (0.4, 0.0))
    pos[:, 0, 0] += np.clip((np.arange(len(pos)) - 20) / 60, 0, 1) * 0.3  # the hip moves on
    steps = realism.detect_steps(pos, FPS)
    assert len(steps) == 1
    s = steps[0]
    assert (s.foot, s.lift_off, s.landing) == ("right", 30, 54)
    assert s.swing_s == pytest.approx(0.4)
    assert s.length_m == pytest.approx(0.4)
    assert s.direction_deg == pytest.approx(0.0, abs=1e-9)
    assert s.lift_m == pytest.approx(0.06, abs=1e-3)
    assert not s.hop


def test_two_steps_in_a_row_and_side_steps():
    pos = step_foot(standing(), "right", 20, 44, (0.3, 0.0))
    pos = step_foot(pos, "left", 50, 80, (0.5, 0.0))
    steps = realism.detect_steps(pos, FPS)
    assert [(s.foot, s.lift_off, s.landing) for s in steps] == [
        ("right", 20, 44),
        ("left", 50, 80),
    ]
    assert [s.swing_s for s in steps] == pytest.approx([0.4, 0.5])
    side = step_foot(standing(), "left", 20, 44, (0.0, 0.25))
    stats = realism.person_stats(side, FPS, push_deg=90.0)
    assert stats["num_steps"] == 1 and stats["hops"] == 0
    assert stats["steps"][0]["direction_deg"] == pytest.approx(90.0)
    assert stats["steps"][0]["direction_error_deg"] == pytest.approx(0.0, abs=1e-9)
    back = realism.person_stats(side, FPS, push_deg=-90.0)
    assert back["steps"][0]["direction_error_deg"] == pytest.approx(180.0)


def test_a_lift_in_place_is_a_hop_and_a_jump_is_two():
    in_place = step_foot(standing(), "right", 30, 42, (0.0, 0.0), height=0.05)
    stats = realism.person_stats(in_place, FPS)
    assert stats["num_steps"] == 1 and stats["hops"] == 1
    assert stats["steps"][0]["length_m"] < realism.MOVE_M
    jump = step_foot(standing(), "right", 30, 50, (0.2, 0.0), height=0.08)
    jump = step_foot(jump, "left", 30, 50, (0.2, 0.0), height=0.08)
    stats = realism.person_stats(jump, FPS)
    assert stats["num_steps"] == 2 and stats["hops"] == 2
    assert 0 < stats["airborne_frames"] < 20 and stats["feet_up_at_end"] == 0
    # the same two steps one after the other are two ordinary steps
    walk = step_foot(standing(), "right", 20, 40, (0.2, 0.0), height=0.08)
    walk = step_foot(walk, "left", 45, 65, (0.2, 0.0), height=0.08)
    assert realism.person_stats(walk, FPS)["hops"] == 0


def test_a_short_flick_has_its_short_swing():
    pos = step_foot(standing(), "left", 40, 44, (0.1, 0.0), height=0.05)
    (s,) = realism.detect_steps(pos, FPS)
    assert s.swing_s == pytest.approx(4 / 60)
    assert s.length_m == pytest.approx(0.1)


def test_no_step_from_a_heel_raise_a_slow_drift_or_a_swing_still_in_the_air():
    pos = standing()
    ankle = RIGHT[0]
    pos[:, ankle, 2] += np.linspace(0.0, 0.05, len(pos))  # heel up 5 cm, toe down
    pos[:, list(LEFT), 0] += np.linspace(0.0, 0.04, len(pos))[:, None]  # 4 cm slide, slow
    stats = realism.person_stats(pos, FPS)
    assert stats["num_steps"] == 0 and stats["steps_under_way"] == 0
    late = step_foot(standing(), "right", 100, 130, (0.4, 0.0))  # lands after the end
    stats = realism.person_stats(late, FPS)
    assert stats["num_steps"] == 0 and stats["steps_under_way"] == 1


def test_a_body_left_hovering_is_airborne_with_its_feet_up():
    pos = standing()
    for foot in ("right", "left"):
        joints = list(realism.FEET[foot])
        pos[30:, joints, 2] += np.minimum(np.arange(90) / 10, 1.0)[:, None] * 0.06
    stats = realism.person_stats(pos, FPS)
    assert stats["num_steps"] == 0 and stats["hops"] == 0  # never lands, so no step
    assert stats["airborne_frames"] > 80 and stats["feet_up_at_end"] == 2
    assert stats["steps_under_way"] == 2
    assert not realism.standing_pose(pos)["heels_ok"]


def test_steps_do_not_depend_on_the_frame_rate():
    pos60 = step_foot(standing(120), "right", 30, 54, (0.4, 0.1))
    pos30 = pos60[::2]
    (a,), (b,) = realism.detect_steps(pos60, 60), realism.detect_steps(pos30, 30)
    assert b.swing_s == pytest.approx(a.swing_s, abs=1 / 30)
    assert b.length_m == pytest.approx(a.length_m)
    assert b.direction_deg == pytest.approx(a.direction_deg)


def test_crossed_legs_and_feet_under_the_floor():
    pos = standing(60)
    assert realism.person_stats(pos)["crossed_frames"] == 0
    sep = realism.lateral_separation(pos)
    assert np.all(sep > 0.1)  # left foot left of the right one
    crossed = step_foot(pos.copy(), "left", 10, 30, (0.05, -0.25))
    stats = realism.person_stats(crossed)
    assert stats["crossed_frames"] > 0 and stats["min_lateral_separation_m"] < 0
    # turned by 180°, the same legs are still not crossed (the pelvis's own left axis)
    turned = pos * np.array([-1.0, -1.0, 1.0])
    assert realism.person_stats(turned)["crossed_frames"] == 0
    low = pos.copy()
    low[20:30, RIGHT[1], 2] = -0.02
    assert realism.person_stats(low)["under_floor"]
    low[20:30, RIGHT[1], 2] = -0.005
    assert not realism.person_stats(low)["under_floor"]


def test_hip_travel_speed_and_rest():
    pos = standing(121)
    t = np.arange(121) / FPS
    moving = t < 1.0
    pos[:, :, 0] += np.where(moving, 0.5 * t, 0.5)[:, None]  # 0.5 m/s for 1 s, then still
    speed = realism.hip_speed(pos, FPS)
    assert speed[5:55] == pytest.approx(0.5)
    assert speed[-1] == pytest.approx(0.0)
    stats = realism.person_stats(pos, FPS, onset_frame=0)
    assert stats["travel_end_m"] == pytest.approx(0.5)
    assert stats["travel_0_25_m"] == pytest.approx(0.125)
    assert stats["peak_hip_speed_m_s"] == pytest.approx(0.5)
    assert stats["rest_s"] == pytest.approx(1.0, abs=3 / FPS)
    assert realism.rest_frame(np.full(10, 0.2)) is None
    assert realism.rest_frame(np.zeros(10)) == 0
    pos[:, :, 0] += np.arange(121)[:, None] * 0.01  # never stops
    assert realism.person_stats(pos, FPS)["rest_s"] is None


def bend_knee(pos, leg, degrees):
    """Bend a leg's knee: rotate the shin (knee → ankle, toe) about the knee's y axis."""
    hip, knee, ankle = realism.LEGS[leg]
    toe = realism.FEET[leg][1]
    a = math.radians(degrees)
    rot = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    out = pos.copy()
    for j in (ankle, toe):
        out[..., j, :] = pos[..., knee, :] + (pos[..., j, :] - pos[..., knee, :]) @ rot.T
    return out


def test_knee_flexion_and_the_standing_pose():
    pos = standing(10)
    base = realism.knee_flexion_deg(pos[0])
    assert np.all(base < 10)
    bent = bend_knee(pos, "left", 30.0)
    flex = realism.knee_flexion_deg(bent[0])
    assert flex[0] == pytest.approx(base[0])
    assert abs(flex[1] - base[1]) == pytest.approx(30.0, abs=base[1] + 1e-6)
    assert realism.standing_pose(pos)["natural"]
    assert not realism.standing_pose(bend_knee(pos, "left", 35.0))["knees_ok"]
    heel = pos.copy()
    heel[-1, RIGHT[0], 2] += 0.04
    result = realism.standing_pose(heel)
    assert not result["heels_ok"] and result["heel_rise_m"] == pytest.approx(0.04)
    wide = pos.copy()
    wide[-1, list(LEFT), 1] += 0.3
    assert not realism.standing_pose(wide)["ankles_ok"]


def test_segment_distances_match_dense_sampling():
    rng = np.random.default_rng(3)
    a0, a1, b0, b1 = (rng.normal(size=(200, 3)) for _ in range(4))
    a1[:5] = a0[:5]  # degenerate segments (points)
    b1[3:8] = b0[3:8]
    a0[10], a1[10] = [0, 0, 1], [0, 0, 1.5]
    b0[10], b1[10] = [0.3, 0, 0.8], [0.3, 0, 1.6]  # parallel, 0.3 apart
    got = realism.segment_distances(a0, a1, b0, b1)
    u = np.linspace(0, 1, 401)
    pa = a0[:, None] + u[None, :, None] * (a1 - a0)[:, None]
    pb = b0[:, None] + u[None, :, None] * (b1 - b0)[:, None]
    dense = np.linalg.norm(pa[:, :, None] - pb[:, None, :], axis=-1).min(axis=(1, 2))
    assert np.all(got <= dense + 1e-12)
    assert got == pytest.approx(dense, abs=2e-3)
    assert got[10] == pytest.approx(0.3)


def test_group_statistics():
    back = standing(120)
    front = standing(120)
    front[..., 0] += 0.6
    back[60:, :, 0] -= 0.03  # the pushed one ends 3 cm behind its start
    front[:, :, 0] += np.linspace(0, 0.2, 120)[:, None]
    g = realism.group_stats(np.stack([back, front]), FPS)
    assert g["front"] == 1 and g["front_moves"]
    assert g["front_travel_m"] == pytest.approx(0.2)
    assert g["pushed_behind"] and g["pushed_along_m"] == pytest.approx(-0.03)
    assert g["pushed_share"] == pytest.approx(0.03 / 0.2)
    hips = np.stack([back[:, 0], front[:, 0]])
    assert g["min_torso_m"] <= np.linalg.norm(hips[0] - hips[1], axis=-1).min()
    assert g["min_head_m"] == pytest.approx(np.linalg.norm(back[:, 5] - front[:, 5], axis=-1).min())
    assert g["rest_s"] is None  # the front one still moves at the end
    still = realism.group_stats(np.stack([standing(30), standing(30) + [0.6, 0, 0]]), FPS)
    assert not still["front_moves"] and not still["pushed_behind"] and still["rest_s"] == 0


def test_bad_input_names_the_problem():
    with pytest.raises(SceneError, match="positions"):
        realism.person_stats(np.zeros((10, 21, 3)))
    with pytest.raises(SceneError, match="NaN"):
        realism.person_stats(np.full((10, 22, 3), np.nan))
    with pytest.raises(SceneError, match="fps"):
        realism.person_stats(standing(10), fps=0)
    with pytest.raises(SceneError, match=r"\(N >= 1"):
        realism.group_stats(standing(10))


@pytest.fixture(scope="module")
def training(data_dir):
    from ldp_core.data import load_trials

    return {s: load_trials(data_dir, s, "train") for s in ("single", "group")}


@pytest.mark.data
def test_recorded_steps_are_as_the_realism_facts_say(training):
    """REALISM_FACTS.md (eval; training alike): swing medians 0.38 / 0.56 s, step lengths
    0.29 / 0.85 m (short / long pushes), no hops; peak hip speeds 0.65 / 1.95 m/s."""
    single = [realism.person_stats(t.positions[0]) for t in training["single"]]
    steps = [s for st in single for s in st["steps"]]
    assert 0.3 <= np.median([s["swing_s"] for s in steps]) <= 0.6
    assert min(s["swing_s"] for s in steps) >= 0.2
    long = [st for st, t in zip(single, training["single"], strict=True) if len(t.push) >= 8]
    long_steps = [s for st in long for s in st["steps"]]
    assert 0.6 <= np.median([s["length_m"] for s in long_steps]) <= 1.1
    assert 1.2 <= np.mean([st["peak_hip_speed_m_s"] for st in long]) <= 2.4
    assert sum(st["num_steps"] > 0 for st in single) >= 0.8 * len(single)
    everybody = single + [realism.person_stats(p) for t in training["group"] for p in t.positions]
    assert sum(st["hops"] for st in everybody) == 0
    assert not any(st["under_floor"] for st in everybody)
    assert all(st["crossed_frames"] == 0 for st in single)


@pytest.mark.data
def test_recorded_groups_touch_but_do_not_overlap(training):
    """REALISM_FACTS.md: torsos ≥ 0.14 m and heads ≥ 0.17 m at the 1st percentile; nobody
    ends behind their start; the front person moves in about half of the trials."""
    groups = [realism.group_stats(t.positions) for t in training["group"]]
    torso = np.array([g["min_torso_m"] for g in groups])
    head = np.array([g["min_head_m"] for g in groups])
    # per-trial minima (training: torsos 0.10 … 0.21 m median, heads 0.09 … 0.22 m median)
    assert torso.min() > 0.08 and np.percentile(torso, 10) >= 0.13
    assert head.min() > 0.06 and np.percentile(head, 10) >= 0.16
    assert not any(g["pushed_behind"] for g in groups)
    moves = sum(g["front_moves"] for g in groups) / len(groups)
    assert 0.3 <= moves <= 0.9
    rest = realism.standing_pose(training["single"][0].positions[0], frame=0)
    assert rest["natural"]
