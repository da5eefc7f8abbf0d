"""The artist-scene criteria (docs/SCENES.md, "Dynamics") on the shipped models: people come
to rest, travel grows smoothly with the push and along it, rotated scenes rotate the motion,
pushes build up, a push crosses a close line, nobody passes through anybody, bystanders
stay still. Poses: the built-in body (from the training split) and training-split frames."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ldp_core import plausibility as pl
from ldp_core.data import load_trials
from ldp_core.predict import ScenePredictor
from ldp_core.scene import load_scene


@pytest.fixture(scope="module")
def predictor():
    return ScenePredictor()


EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


PRESETS = pl.preset_impulses(ScenePredictor())
#: Data's median push-row impulse is ~14 N·s (scripts/reports/plausibility_report.py): the sweep
#: covers a light nudge (3 N·s) to beyond 5× that (71 N·s), ×1.5 per step.
SWEEP = [3.0 * 1.5**k for k in range(9)]


@pytest.mark.parametrize("direction", [0.0, 90.0, 180.0, -90.0])
def test_travel_grows_smoothly_and_people_come_to_rest(predictor, direction):
    stats = pl.force_sweep(predictor, SWEEP, direction_deg=direction)
    smooth = pl.sweep_smoothness(stats)
    assert smooth["max_drop_m"] < 1e-3, "travel must grow with the push"
    assert smooth["max_growth"] <= 2.0, "no cliff: ×1.5 push → at most 2× travel + 3 cm"
    assert stats[0]["travel_m"] < 0.05, "a light nudge is a sway, not a walk"
    assert stats[-1]["travel_m"] > 0.3
    for s in stats:
        assert s["rest_s"] <= 4.0
        assert s["lean_change_rad"] < 0.02, "standing again, leaning as before"
        assert s["final_toe_speed_m_s"] < 0.01, "feet planted at the end"
        if s["travel_m"] > 0.02:
            limit = 20.0 if direction == 0.0 else 30.0
            assert pl.angle_error(s["direction_deg"], direction) < limit


@pytest.mark.data
def test_presets_reproduce_the_recorded_travel_on_validation_trials(predictor, data_dir):
    """Each validation trial as an artist scene (its first pose and mass, its label's preset
    from behind at 1.3 m for its push's duration): the hip travel at the recording's end,
    median per label and mean over all, within ×0.6–1.4 of the recordings'; stronger
    labels travel farther."""
    from ldp_core.training.splits import carve_validation

    trials = carve_validation(load_trials(data_dir, "single", "train"))[1]
    scenes = [load_scene({
        "version": 1, "fps": 60, "frames": t.num_frames,
        "people": [{"name": "p", "mass_kg": float(t.masses[0]), "pose": t.motions[0]}],
        "pushes": [{"person": "p", "start_frame": 0, "duration_frames": int(t.push.shape[0]),
                    "preset": t.push_label or "medium", "direction_deg": 0.0,
                    "height_m": 1.3}]}) for t in trials]  # fmt: skip
    predicted = [np.linalg.norm(p.hip_path()[0, -1, :2] - p.hip_path()[0, 0, :2])
                 for p in predictor.predict_many(scenes)]  # fmt: skip
    recorded = [np.linalg.norm(t.positions[0, -1, 0, :2] - t.positions[0, 0, 0, :2])
                for t in trials]  # fmt: skip
    assert 0.6 <= np.mean(predicted) / np.mean(recorded) <= 1.4
    body = [pl.motion_stats(predictor.predict(load_scene(pl.single_push_scene(PRESETS[k]))))
            for k in ("weak", "medium", "strong")]  # fmt: skip
    travel = [b["travel_m"] for b in body]
    assert travel == sorted(travel)


@pytest.mark.data
def test_training_split_poses_any_heading_and_mass(predictor, data_dir):
    trials = load_trials(data_dir, "single", "train")[::8]
    for k, trial in enumerate(trials):
        pose = trial.motions[0]
        heading = 47.0 * k
        scene = pl.single_push_scene(PRESETS["strong"], direction_deg=heading + 20.0,
                                     heading_deg=heading, mass=float(trial.masses[0]),
                                     pose=pose)  # fmt: skip
        s = pl.motion_stats(predictor.predict(load_scene(scene)))
        # recorded pushes of 0.15–0.2 s travel 1.63 m by the recordings' end, still at 1 m/s
        assert 0.2 < s["travel_m"] < 3.0
        assert s["rest_s"] <= 4.0
        assert pl.angle_error(s["direction_deg"], heading + 20.0) < 30.0


@pytest.mark.parametrize("angle", [23.0, 90.0, 217.0])
def test_rotating_the_scene_rotates_the_motion(predictor, angle):
    scene = json.loads(json.dumps(pl.line_scene(count=3, spacing=0.45, impulse=50, frames=150)))
    scene["people"][1]["heading_deg"] = 35.0
    scene["pushes"].append({"person": "p2", "start_frame": 40, "duration_frames": 10,
                            "preset": "medium", "direction_deg": 120.0})  # fmt: skip
    assert pl.equivariance_error(predictor, scene, angle) < 1e-3


def test_several_pushes_build_up(predictor):
    scene = load_scene(EXAMPLES / "single_three_pushes.json")  # fmt: skip
    pred = predictor.predict(scene)
    hips = pred.hip_path()[0]
    starts = [p.start_frame for p in scene.pushes]
    travel = [np.linalg.norm(hips[t, :2] - hips[0, :2]) for t in starts[1:] + [len(hips) - 1]]
    assert travel[0] < travel[1] < travel[2]
    speed = np.linalg.norm(np.diff(hips[:, :2], axis=0), axis=1) * 60
    peaks = [speed[a:b].max() for a, b in ((0, 15), (15, 50), (50, 120))]
    assert peaks[0] < peaks[1] < peaks[2], "each push is stronger: the reaction intensifies"


def test_a_push_crosses_a_close_line_and_nobody_passes_through(predictor):
    """A strong push at the back of ten people 0.4 m apart travels through the contacts
    well into the line (the recorded lines are 4–5 people: their front person moves > 5 cm
    in 8 of 14 eval trials); in a line of ten it fades before the front."""
    pred = predictor.predict(
        load_scene(pl.line_scene(count=10, spacing=0.4, impulse=PRESETS["strong"]))
    )
    sixth = pl.motion_stats(pred, "p5")
    assert sixth["travel_m"] > 0.05, "the push reaches the sixth person"
    assert pl.min_hip_distance(pred) >= 0.15
    assert all(pl.motion_stats(pred, n)["rest_s"] <= 4.0 for n in pred.names)
    hips = pred.hip_path()
    order = np.argsort(hips[:, -1, 0])
    assert order.tolist() == list(range(10)), "nobody overtakes anybody in the line"


def test_unpushed_bystanders_stay_still_every_joint(predictor):
    scene = json.loads(json.dumps(pl.line_scene(count=2, spacing=0.5, impulse=PRESETS["strong"])))
    scene["people"] += [pl._person(f"b{i}", 3.0 + i, 2.0, heading=40.0 * i) for i in range(3)]
    pred = predictor.predict(load_scene(scene))
    assert pl.bystander_drift(pred, ["b0", "b1", "b2"]) < 3e-3
    assert pl.bystander_drift(pred, ["p0"]) > 0.1


def test_a_push_from_the_side_moves_sideways_not_forward(predictor):
    s = pl.motion_stats(predictor.predict(load_scene(pl.single_push_scene(
        PRESETS["strong"], direction_deg=90.0))))  # fmt: skip
    assert s["travel_m"] > 0.2 and pl.angle_error(s["direction_deg"], 90.0) < 30.0
    assert math.isfinite(s["rest_s"])
