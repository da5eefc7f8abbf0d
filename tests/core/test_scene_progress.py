"""The stretches of a scene's prediction that used to be silent report progress (issue 16,
"Progress that moves"): turning the pendulum states into world axes after the rollout (one
report per ``WORLD_CHUNK`` people, the same bits as one ``state_in_frame`` call) and the
output guard, which now checks each person just before writing their BVH."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ldp_core import predict
from ldp_core.bvh import Motion
from ldp_core.errors import LDPError, SceneError
from ldp_core.physics.frames import state_in_frame
from ldp_core.predict import ScenePredictor, world_chunks, world_states
from ldp_core.predict_io import write_outputs
from ldp_core.runtime.clearance import clearance_units
from ldp_core.scene import load_scene

SCENE = {
    "version": 1, "fps": 30, "frames": 12,
    "people": [{"name": f"p{k}", "mass_kg": 70, "pose": "default", "position_m": [0.6 * k, 0],
                "heading_deg": 40.0 * k - 60} for k in range(5)],
    "pushes": [{"person": "p0", "start_frame": 1, "duration_frames": 3, "force_N": [300, 0, 0]}],
}  # fmt: skip


def test_world_states_are_state_in_frame_bit_for_bit(monkeypatch):
    monkeypatch.setattr(predict, "WORLD_CHUNK", 2)
    rng = np.random.default_rng(3)
    q = rng.normal(0, 0.3, (7, 25, 4))
    qd = rng.normal(0, 0.5, (7, 25, 4))
    for still in (1, 4, 5):  # people whose state never changes are turned once and held
        q[still], qd[still] = q[still, :1], qd[still, :1]
    qd[6, 10:] = qd[6, :1]  # still only from frame 10: turned in full
    heading = np.array([0.0, -0.0, 1.2, -2.9, 0.7, 0.0, 3.1])
    calls = []
    got_q, got_qd = world_states(q, qd, heading, calls.append)
    psi = heading[:, None]
    want_q, want_qd = state_in_frame(q, qd, psi + 0 * q[..., 0], 0 * psi)
    assert got_q.tobytes() == want_q.tobytes() and got_qd.tobytes() == want_qd.tobytes()
    assert calls == list(range(1, world_chunks(7) + 1)) == [1, 2, 3, 4]


def test_the_prediction_reports_while_turning_states_into_world_axes(monkeypatch):
    monkeypatch.setattr(predict, "WORLD_CHUNK", 1)
    scene = load_scene(SCENE)
    calls = []
    prediction = ScenePredictor().predict(scene, lambda done, total: calls.append((done, total)))
    steps = 22  # (12 - 1) frames at 30 fps = 22 steps of 60 Hz
    clearing = clearance_units(len(SCENE["people"]))  # after the body stage
    total = steps + len(SCENE["people"]) + steps + clearing + 1
    assert {t for _, t in calls} == {total}
    done = [d for d, _ in calls]
    assert done == sorted(done) and done[-1] == total
    turned = [d for d in done if steps < d <= steps + len(SCENE["people"])]
    assert sorted(set(turned)) == list(range(steps + 1, steps + 6)), done  # one per person
    body_end = 2 * steps + len(SCENE["people"])
    assert any(body_end < d <= body_end + clearing for d in done), done  # the clearance's
    monkeypatch.setattr(predict, "WORLD_CHUNK", 64)
    again = ScenePredictor().predict(scene)
    for name in scene.names:  # the chunking does not change the motion
        assert np.array_equal(again.motions[name].rotations, prediction.motions[name].rotations)
    assert np.array_equal(again.q, prediction.q) and np.array_equal(again.qd, prediction.qd)


def test_the_guard_checks_each_person_as_their_file_is_written(tmp_path):
    prediction = ScenePredictor().predict(load_scene(SCENE))
    sunk = prediction.motions["p3"]
    sunk = Motion(sunk.offsets, sunk.root_positions - [0, 0, 0.5], sunk.rotations,
                  frame_time=sunk.frame_time)  # fmt: skip
    bad = dataclasses.replace(prediction, motions={**prediction.motions, "p3": sunk})
    calls = []
    with pytest.raises(LDPError, match="prediction of 'p3': a joint is .* under the floor"):
        write_outputs(bad, tmp_path / "shot", progress=lambda *c: calls.append(c))
    assert [done for _, done, _ in calls] == [1, 2, 3]  # p0–p2 written, then the refusal
    assert list(tmp_path.iterdir()) == []  # and nothing of the run remains


def test_a_crowd_reports_as_it_loads_and_is_checked_in_one_pass():
    from ldp_core.crowd import crowd_scene
    from ldp_core.scene import LOAD_CHUNK

    data = crowd_scene(2 * LOAD_CHUNK + 100, 2)
    calls = []
    scene = load_scene(data, progress=lambda done, total: calls.append((done, total)))
    total = 2 * LOAD_CHUNK + 100
    assert calls == [(LOAD_CHUNK, total), (2 * LOAD_CHUNK, total), (total, total)]
    assert len(scene.people) == total
    # The batched pose checks still name the first person whose pose fails, in order.
    data["people"][LOAD_CHUNK + 7]["pose"] = {"default": True, "height_m": 2.2}
    data["people"][LOAD_CHUNK + 9]["mass_kg"] = 1.0
    with pytest.raises(SceneError, match=rf"people\[{LOAD_CHUNK + 7}\]\.pose: .* tall"):
        load_scene(data)


def test_the_cli_shows_the_load_only_when_it_takes_a_while(capsys):
    from ldp_core.predict_cli import _Progress

    quick = _Progress()
    quick.load(1024, 2048)
    quick.load(2048, 2048)
    assert capsys.readouterr().err == ""  # a small scene loads silently
    slow = _Progress()
    slow.start -= 1.0  # loading began a second ago
    slow.load(1024, 2048)
    slow.load(2048, 2048)
    assert capsys.readouterr().err == "[load]  50% (1024/2048)\n[load] 100% (2048/2048)\n"
