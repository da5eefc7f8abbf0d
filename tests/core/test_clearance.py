"""Clearance between upper bodies (``runtime.clearance``), on the built-in body."""

import numpy as np
import pytest

from ldp_core.bvh import Motion
from ldp_core.kinematics import forward_kinematics
from ldp_core.realism import closest_approach
from ldp_core.runtime.clearance import HEAD_CLEARANCE_M, clear_upper_bodies
from ldp_core.scene import default_pose, place_pose
from ldp_core.skeleton import HEAD, LOWER_BODY, UPPER_BODY

FRAMES = 90


def _lean_forward(rot: np.ndarray, angle: float) -> np.ndarray:
    """Local rotations with joint 1 (the spine's base) leant forward (+x) by ``angle``."""
    c, s = np.cos(angle), np.sin(angle)
    turn = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # about +y: top to +x
    out = rot.copy()
    out[1] = rot[0].T @ turn @ rot[0] @ rot[1]
    return out


def _walker(x0: float, travel: float, lean: float, y: float = 0.0) -> Motion:
    """The built-in body moving ``travel`` m along +x over the shot, leaning forward up to
    ``lean`` rad in the middle (a smooth bump)."""
    pose = place_pose(default_pose(), 0.0, [x0, y])
    t = np.linspace(0.0, 1.0, FRAMES)
    bump = np.sin(np.pi * t) ** 2
    root = np.repeat(pose.root_positions[:1], FRAMES, axis=0)
    root[:, 0] += travel * (3 * t**2 - 2 * t**3)
    rot = np.stack([_lean_forward(pose.rotations[0], lean * b) for b in bump])
    return Motion(pose.offsets, root, rot)


def _positions(motions):
    return np.stack([forward_kinematics(m.offsets, m.root_positions, m.rotations)
                     for m in motions])  # fmt: skip


def _line(lean: float = 0.7, gap: float = 0.33):
    """A pushed person leaning into a still one in front of them."""
    return [_walker(0.0, 0.0, lean), _walker(gap, 0.0, 0.0)]


def test_heads_that_come_too_close_are_leant_apart():
    motions = _line()
    before = closest_approach(_positions(motions))["min_head_m"]
    assert before < 0.13  # the scene really brings the heads together
    out = clear_upper_bodies(motions, np.array([True, False]))
    after = closest_approach(_positions(out))["min_head_m"]
    assert after >= HEAD_CLEARANCE_M - 0.01


def test_a_still_person_and_the_lower_bodies_are_not_changed():
    motions = _line()
    out = clear_upper_bodies(motions, np.array([True, False]))
    assert out[1] is motions[1]  # the still one is handed back as it was
    a, b = _positions(motions)[0], _positions(out)[0]
    np.testing.assert_array_equal(a[:, list(LOWER_BODY)], b[:, list(LOWER_BODY)])
    assert np.abs(a[:, list(UPPER_BODY)] - b[:, list(UPPER_BODY)]).max() > 0.03


def test_both_moving_share_the_lean():
    motions = [_walker(0.0, 0.0, 0.45), _walker(0.33, 0.0, -0.3)]
    out = clear_upper_bodies(motions, np.array([True, True]))
    before, after = _positions(motions), _positions(out)
    moved = np.linalg.norm(after[:, :, HEAD] - before[:, :, HEAD], axis=-1).max(axis=1)
    assert moved.min() > 0.02 and moved.max() < 3 * moved.min()
    assert closest_approach(after)["min_head_m"] >= HEAD_CLEARANCE_M - 0.01


def test_people_with_room_are_handed_back_unchanged():
    far = [_walker(0.0, 0.3, 0.7), _walker(2.0, 0.0, 0.0)]
    out = clear_upper_bodies(far, np.array([True, False]))
    assert all(a is b for a, b in zip(far, out, strict=True))
    near_ok = _line(lean=0.0, gap=0.4)  # upright, heads 0.4 m apart: nothing to do
    out = clear_upper_bodies(near_ok, np.array([True, True]))
    np.testing.assert_array_equal(_positions(out), _positions(near_ok))


def test_people_standing_close_keep_their_first_pose():
    # Heads closer than the clearance already at frame 0: only a further approach counts.
    motions = _line(lean=0.2, gap=0.15)
    first = closest_approach(_positions(motions)[:, :2])["min_head_m"]
    assert first < HEAD_CLEARANCE_M
    out = clear_upper_bodies(motions, np.array([True, False]))
    np.testing.assert_array_equal(_positions(out)[:, 0], _positions(motions)[:, 0])
    assert closest_approach(_positions(out))["min_head_m"] >= first - 0.01


def test_continuous_in_the_positions():
    motions = _line()
    moved = _line(gap=0.331)  # the person in front 1 mm further away
    a = _positions(clear_upper_bodies(motions, np.array([True, False])))
    b = _positions(clear_upper_bodies(moved, np.array([True, False])))
    b[1] -= np.array([0.001, 0.0, 0.0])  # their own shift taken out
    assert np.abs(a - b).max() < 0.003


def test_progress_runs_to_the_end_and_can_stop():
    motions = _line()
    calls = []
    clear_upper_bodies(motions, np.array([True, False]), lambda d, t: calls.append((d, t)))
    done = [d for d, _ in calls]
    assert done == sorted(done) and calls[-1][0] == calls[-1][1] and len(calls) > 3

    class Stop(Exception):
        pass

    def stop(done, total):
        raise Stop

    with pytest.raises(Stop):
        clear_upper_bodies(motions, np.array([True, False]), stop)
