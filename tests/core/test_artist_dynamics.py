"""The artist regime's pendulums on the shipped model set (its artist stage): time-shift
invariance, mirror symmetry, continuity, and that a push travels down a line."""

import json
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
    ``moved`` m along y → hip paths (N, S+1, 3)."""
    scene = json.loads((EXAMPLES / "line5.json").read_text())
    push = scene["pushes"][0]
    force = scale * predictor.presets()["force_N"][push.pop("preset")]
    push.pop("direction_deg", None)
    push["force_N"] = [force, 0.0, 0.0]
    scene["people"][1]["position_m"][1] += moved
    return predictor.predict(load_scene(scene)).hip_path()


@pytest.mark.parametrize("change", ["p1 1 mm aside", "push 1 % stronger"])
def test_a_small_change_changes_the_pendulums_a_little(predictor, change):
    """examples/line5.json: one person 1 mm aside, or the push 1 % stronger, moves every
    hip (pendulum) by less than 2.5 cm. Issue 14 asks ≤ 1 cm on every joint; the shipped
    pendulums reach ~1.8 cm (a learned reaction that follows the capture point amplifies a
    deflection in a collision), the body stage adds more: REALISM.md, (c). A regression
    guard, not the target."""
    base = line5(predictor)
    other = line5(predictor, moved=0.001) if "aside" in change else line5(predictor, 1.01)
    shift = np.abs(other - base).max(axis=(1, 2))
    if "aside" in change:
        shift[1] -= 0.001
    assert shift.max() < 0.025, shift


def test_a_strong_push_travels_down_a_line(predictor):
    """examples/line10_close.json: the pushed person travels farthest, the push reaches
    well into the line, and it fades along it."""
    pred = predictor.predict(load_scene(EXAMPLES / "line10_close.json"))
    hips = pred.hip_path()
    travel = np.linalg.norm(hips[:, -1, :2] - hips[:, 0, :2], axis=-1)
    assert travel[0] == travel.max()
    assert travel[4] > 0.1
    assert travel[1] > travel[3] > travel[6]
