"""The one body stage (runtime/body_stage.py): the Ray engine's call site gives what
``predict`` gives, progress comes during the body, bystanders keep their first pose
exactly, bad settings are refused by name."""

import dataclasses

import numpy as np
import pytest

from ldp_core import plausibility as pl
from ldp_core.errors import LDPError
from ldp_core.predict import ScenePredictor
from ldp_core.runtime.body_stage import BodyConfig, BodyStage
from ldp_core.scene import load_scene


@pytest.fixture(scope="module")
def predictor():
    return ScenePredictor()


@pytest.fixture(scope="module")
def line(predictor):
    scene = load_scene(pl.line_scene(count=3, spacing=0.5, impulse=50, frames=120))
    return scene, predictor.predict(scene)


def test_restoring_a_part_of_the_scene_gives_the_same_bodies(predictor, line):
    """The Ray engine restores batches of people without their pushes
    (``ScenePredictor.restore_people``): the same motions as ``predict``."""
    scene, pred = line
    out, heading, height, protocol = predictor.simulate(scene)
    q_world, _ = pred.q, pred.qd
    for a, b in ((0, 3), (1, 3)):
        part = dataclasses.replace(scene, people=scene.people[a:b], pushes=())
        motions = predictor.restore_people(part, out.q[0, a:b], out.qd[0, a:b],
                                           out.rod[0, a:b], q_world[a:b], height[a:b],
                                           protocol)  # fmt: skip
        for name, motion in zip(part.names, motions, strict=True):
            np.testing.assert_array_equal(motion.rotations, pred.motions[name].rotations)
            np.testing.assert_array_equal(motion.root_positions, pred.motions[name].root_positions)


def test_progress_is_reported_through_the_body(predictor, line):
    scene, _ = line
    calls = []
    predictor.predict(scene, progress=lambda done, total: calls.append((done, total)))
    done = [c[0] for c in calls]
    assert done == sorted(done) and done[-1] == calls[-1][1]
    steps = scene.frames - 1
    body = [d for d in done if d > steps]  # after the rollout's steps
    # Restoration starts when the pendulums first move (the push's start frame).
    assert len(body) >= scene.frames - pl.PUSH_START - 2, "one report per restored frame"


def test_a_bystander_keeps_the_first_pose_bit_for_bit(predictor):
    scene = pl.single_push_scene(40.0, frames=90)
    scene["people"].append(pl._person("b", 0.0, 2.0, heading=70.0))
    pred = predictor.predict(load_scene(scene))
    motion, first = pred.motions["b"], load_scene(scene).people[1].pose
    assert np.all(motion.rotations == first.rotations[0])
    assert np.all(motion.root_positions == first.root_positions[0])


def test_feet_off_keeps_the_settling_and_bone_lengths(predictor):
    scene = load_scene(pl.single_push_scene(60.0, frames=300))
    off = ScenePredictor(foot_contact=False).predict(scene).positions("p")
    on = predictor.predict(scene).positions("p")
    bones = [(0, 14), (14, 15), (15, 16), (16, 17), (0, 18), (18, 19), (19, 20), (20, 21)]
    for a, b in bones:
        length_on = np.linalg.norm(on[:, a] - on[:, b], axis=-1)
        length_off = np.linalg.norm(off[:, a] - off[:, b], axis=-1)
        np.testing.assert_allclose(length_on, length_off, atol=1e-9)
    np.testing.assert_allclose(on[-1, :14], off[-1, :14] + (on[-1, 0] - off[-1, 0]), atol=1e-9)


@pytest.mark.parametrize(
    ("field", "value"),
    [("artist_feet", "skate"), ("protocol_feet", None), ("settle_s", 0.0), ("group", 0)],
)
def test_bad_settings_are_refused_by_name(field, value):
    with pytest.raises(LDPError, match=field):
        BodyConfig(**{field: value})


def test_threads_must_be_positive(predictor):
    with pytest.raises(LDPError, match="threads"):
        BodyStage(predictor.core.restorer, threads=0)


def test_the_pelvis_is_turned_only_as_far_as_keeps_the_feet_uncrossed():
    """A restored pelvis turned 20° clockwise against a 0.8 m stride would put the left
    foot right of the right one (seen from the pelvis): the yaw is clamped to keep 5 cm
    between them; a frame whose feet are in order keeps its rotation bit for bit."""
    from ldp_core.runtime.body_stage import _square_pelvis
    from ldp_core.runtime.steps import FootPlan

    frames = 2
    yaw = np.radians(-20.0)
    rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    rot = np.broadcast_to(np.eye(3), (frames, 22, 3, 3)).copy()
    rot[0, 0] = rz
    pos = np.zeros((frames, 22, 3))
    pos[0, 14, :2], pos[0, 18, :2] = rz[:2, :2] @ [0, -0.09], rz[:2, :2] @ [0, 0.09]
    pos[1, 14, :2], pos[1, 18, :2] = [0, -0.09], [0, 0.09]
    ankles = np.zeros((frames, 2, 3))
    ankles[:, 0, :2] = [0.4, -0.07]  # right foot ahead
    ankles[:, 1, :2] = [-0.4, 0.07]  # left foot behind
    plan = FootPlan(ankles, ankles.copy(), [])
    before = rot.copy()
    assert _square_pelvis(rot, pos, plan, 0.05)
    np.testing.assert_array_equal(rot[1], before[1])
    left = rot[0, 0] @ [0.0, 1.0, 0.0]
    gap = (ankles[0, 1, :2] - ankles[0, 0, :2]) @ left[:2]
    assert gap == pytest.approx(0.05, abs=1e-9)
    assert not _square_pelvis(rot, pos[1:].repeat(2, 0), plan, 0.05)


def _shifted(scene: dict, frames: int) -> dict:
    out = dict(scene, frames=scene["frames"] + frames)
    out["pushes"] = [dict(p, start_frame=p["start_frame"] + frames) for p in scene["pushes"]]
    return out


def test_standing_still_first_changes_no_body(predictor):
    """Time-shift invariance of the whole artist prediction: the same line pushed 40 frames
    later (people standing still first) gives the same bodies after the push (≤ 1 mm),
    because each restoration starts when that person's pendulum first moves."""
    scene = pl.line_scene(count=3, spacing=0.5, impulse=50, frames=150)
    base = predictor.predict(load_scene(scene))
    late = predictor.predict(load_scene(_shifted(scene, 40)))
    for name in base.names:
        a, b = base.positions(name), late.positions(name)[40:]
        assert np.abs(a - b).max() <= 1e-3, name
        assert np.abs(late.positions(name)[:41] - a[0]).max() <= 1e-9, "still before the push"


def test_the_seed_samples_a_repeatable_variation_of_the_body(predictor):
    """seed 0 = the samplers' own codes; another seed = a sampled variation of the body
    (same seed, same bake; another seed, another variation), the pendulum and so the hip
    path unchanged, still on the floor with no hops; a person's variation does not depend
    on who else is in the scene."""
    from ldp_core import realism

    scene = pl.line_scene(count=3, spacing=0.5, impulse=60, frames=150)
    runs = {s: predictor.predict(load_scene(dict(scene, seed=s))) for s in (0, 1, 2)}
    again = predictor.predict(load_scene(dict(scene, seed=1)))
    for name in runs[0].names:
        pos = {s: runs[s].positions(name) for s in runs}
        np.testing.assert_array_equal(again.positions(name), pos[1])
        np.testing.assert_allclose(runs[1].q, runs[0].q)
        stats = realism.person_stats(pos[1])
        assert not stats["under_floor"] and not any(s["hop"] for s in stats["steps"])
    moved = np.linalg.norm(runs[1].positions("p0") - runs[0].positions("p0"), axis=-1)
    other = np.linalg.norm(runs[2].positions("p0") - runs[1].positions("p0"), axis=-1)
    assert 0.02 < moved.max() < 0.4 and other.max() > 0.02, (moved.max(), other.max())


def test_a_variation_is_drawn_from_the_seed_and_the_name_alone():
    """``latent_variation``: the same (seed, name) gives the same offsets whoever else is
    drawn with it; another name or seed others; stationary with the asked scale."""
    from ldp_core.runtime.restoration import latent_variation

    low, up = latent_variation([(7, "a"), (7, "b")], 600, (8, 16), 0.5)
    solo_low, solo_up = latent_variation([(7, "a")], 600, (8, 16), 0.5)
    assert low.shape == (2, 600, 8) and up.shape == (2, 600, 16)
    np.testing.assert_array_equal(low[0], solo_low[0])
    np.testing.assert_array_equal(up[0], solo_up[0])
    assert not np.allclose(low[0], low[1])
    assert not np.allclose(latent_variation([(8, "a")], 600, (8, 16), 0.5)[0], solo_low)
    assert 0.35 < np.concatenate([low, up], -1).std() < 0.65
    step = np.abs(np.diff(up, axis=1)).mean()
    assert step < 0.03, "smooth from frame to frame (white noise: 0.56)"


def test_frame_0_is_the_pose_given_even_with_straight_legs(predictor):
    """A push at frame 0 on the built-in body (legs nearly straight): frame 0 of the result
    is the scene's pose (the add-on starts a character's reaction from its own pose), the
    legs only then limited to 0.99 of their length."""
    from ldp_core.kinematics import motion_positions

    scene = {"version": 1, "fps": 60, "frames": 41,
             "people": [{"name": "a", "mass_kg": 70, "pose": "default"}],
             "pushes": [{"person": "a", "start_frame": 0, "duration_frames": 12,
                         "preset": "strong"}]}  # fmt: skip
    loaded = load_scene(scene)
    pred = predictor.predict(loaded)
    got = motion_positions(pred.motions["a"])
    given = motion_positions(loaded.people[0].pose)[0]
    np.testing.assert_allclose(got[0], given, atol=1e-9)
    assert np.abs(got[1] - got[0]).max() < 0.01
