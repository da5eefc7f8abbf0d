"""The artist regime's pendulums on the shipped model set (its artist stage): time-shift
invariance, mirror symmetry, continuity, and that a push travels down a line."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ldp_core.predict import ScenePredictor
from ldp_core.scene import load_scene

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="module")
def predictor():
    predictor = ScenePredictor()
    assert predictor.has_artist_stage, "the shipped set has the learned artist stage"
    return predictor


def pair(frames, start, y=0.02):
    return {"version": 1, "fps": 60, "frames": frames,
            "people": [{"name": "a", "mass_kg": 70, "pose": "default"},
                       {"name": "b", "mass_kg": 80, "pose": "default", "position_m": [0.35, y]}],
            "pushes": [{"person": "a", "start_frame": start, "duration_frames": 12,
                        "preset": "strong"}]}  # fmt: skip


def test_standing_still_before_the_push_changes_nothing(predictor):
    """The same push 40 frames later gives the same pendulum motion, shifted."""
    late = predictor.simulate(load_scene(pair(160, 40)))[0]
    early = predictor.simulate(load_scene(pair(120, 0)))[0]
    np.testing.assert_allclose(late.q[0, :, 40:], early.q[0], atol=1e-5)
    assert np.abs(early.q[0, 1, -1, :2] - early.q[0, 1, 0, :2]).max() > 0.05  # b was pushed on


def test_a_push_to_the_left_mirrors_one_to_the_right(predictor):
    """The built-in body turned to face +x: the learned reaction is mirror-symmetric about
    the push, so ±90° pushes give mirrored cart paths (the body's own small asymmetry
    aside: its standing lean is taken out by the twin)."""
    paths = []
    for direction in (90.0, -90.0):
        scene = {"version": 1, "fps": 60, "frames": 240,
                 "people": [{"name": "p", "mass_kg": 75, "pose": "default"}],
                 "pushes": [{"person": "p", "start_frame": 5, "duration_frames": 12,
                             "preset": "strong", "direction_deg": direction}]}  # fmt: skip
        out, heading, _, _ = predictor.simulate(load_scene(scene))
        paths.append(out.q[0, 0, :, :2])
    left, right = paths
    assert abs(left[-1, 1]) > 0.3
    assert abs(left[-1, 1] + right[-1, 1]) < 0.1 * abs(left[-1, 1])


def line5(predictor, scale=1.0, moved=0.0):
    """examples/line5.json with its preset as a Cartesian force × ``scale`` and p1 moved
    ``moved`` m along y → every joint of everybody (N, T, 22, 3)."""
    scene = json.loads((EXAMPLES / "line5.json").read_text())
    push = scene["pushes"][0]
    force = scale * predictor.presets()["force_N"][push.pop("preset")]
    push.pop("direction_deg", None)
    push["force_N"] = [force, 0.0, 0.0]
    scene["people"][1]["position_m"][1] += moved
    prediction = predictor.predict(load_scene(scene))
    return np.stack([prediction.positions(name) for name in prediction.names])


#: Measured (REALISM.md, (c)): with the push 1 % weaker the third person's first step
#: starts 0.30 frames (5 ms) later — their reaction, the integral of their activity, comes
#: later — and their toe moves 1.04 cm; the fifth person's hand 1.12 cm (their hip 0.53 cm).
#: The landings themselves move ≤ 2× as far as the capture point (``StepConfig.catch_gain``).
STEP_TIMING = pytest.mark.xfail(strict=True, reason="a first step 5 ms later; a hand 1.12 cm")
#: Measured since the artist network sees the standing lean along the fall
#: (``self_frame.lean_aligned``): with the push 1 % stronger the second person ends 1.15 cm
#: shorter (their travel over 0.98-1.02x: 0.325, 0.332, 0.335 at 1.00x, 0.324, 0.317 m — a
#: kink, not a jump; 0.94 cm before the view, which cost the front-push cliff and 27-degree
#: side-push travel errors).
SECOND_PERSON_KINK = pytest.mark.xfail(strict=True, reason="the second person: 1.15 cm")


def _joint_change(predictor, change):
    base = line5(predictor)
    if "aside" in change:
        other = line5(predictor, moved=0.001)
    else:
        other = line5(predictor, 1.01 if "stronger" in change else 0.99)
    if "aside" in change:
        other[1, ..., 1] -= 0.001  # p1's own shift taken out
    return np.linalg.norm(other - base, axis=-1).max(axis=(1, 2))  # (N,) m


@pytest.mark.parametrize(
    "change",
    [
        "p1 1 mm aside",
        pytest.param("push 1 % stronger", marks=SECOND_PERSON_KINK),
        pytest.param("push 1 % weaker", marks=STEP_TIMING),
    ],
)
def test_a_small_change_changes_every_joint_by_at_most_1_cm(predictor, change):
    """examples/line5.json: one person 1 mm aside, or the push 1 % stronger, moves no
    joint of anybody by more than 1 cm at any frame (issue 14's target; REALISM.md, (c),
    checks every person and both directions)."""
    change_m = _joint_change(predictor, change)
    assert change_m.max() <= 0.01, change_m


@pytest.mark.parametrize("change", ["p1 1 mm aside", "push 1 % stronger", "push 1 % weaker"])
def test_a_small_change_never_jumps(predictor, change):
    """The regression guard beside the target: no joint of anybody moves by more than 3 cm
    (a flip of a discrete choice moves a foot by a whole step, 20-50 cm)."""
    change_m = _joint_change(predictor, change)
    assert change_m.max() < 0.03, change_m


#: Measured (REALISM.md, (c), other examples): in examples/line4.json the front person's
#: travel is not continuous in the push (1.00×: 0.44 m, 1.01×: 0.91 m; 0.97–1.03× gives
#: 0.38–0.99 m, not monotone): they are hit through the body contact in one or two frames
#: (a 1241 N one-frame impulse, or 638 N and 217 N a frame earlier), and the learned
#: reaction to that hit either recovers or staggers on. Contact sub-steps (tried, not
#: shipped) make it smooth but steep — the front person then travels 2 m, twice the pushed
#: one. diamond13.json: 29 cm, line10_close.json: 6.6 cm.
FRONT_PERSON_BIFURCATES = pytest.mark.xfail(
    strict=True, reason="line4's front person: 56 cm for a 1 % stronger push"
)


@FRONT_PERSON_BIFURCATES
def test_a_stronger_push_on_a_line_of_four_changes_every_joint_by_at_most_1_cm(predictor):
    def line4(scale):
        scene = json.loads((EXAMPLES / "line4.json").read_text())
        for push in scene["pushes"]:
            force = scale * predictor.presets()["force_N"][push.pop("preset")]
            azimuth = math.radians(push.pop("direction_deg", 0.0))
            push["force_N"] = [force * math.cos(azimuth), force * math.sin(azimuth), 0.0]
        prediction = predictor.predict(load_scene(scene))
        return np.stack([prediction.positions(name) for name in prediction.names])

    change = np.linalg.norm(line4(1.01) - line4(1.0), axis=-1)
    assert change.max() <= 0.01, change.max(axis=(1, 2))


def test_a_strong_push_travels_down_a_line(predictor):
    """examples/line10_close.json: the pushed person travels farthest, the push reaches
    well into the line, and it fades along it."""
    pred = predictor.predict(load_scene(EXAMPLES / "line10_close.json"))
    hips = pred.hip_path()
    travel = np.linalg.norm(hips[:, -1, :2] - hips[:, 0, :2], axis=-1)
    assert travel[0] == travel.max()
    assert travel[4] > 0.1
    assert travel[1] > travel[3] > travel[6]
