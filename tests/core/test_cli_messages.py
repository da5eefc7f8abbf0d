"""What ``ldp predict`` prints reads right (issue 16, "Docs that are true"): one BVH file is
"1 BVH file", a bystander nobody pushed and who never moved says so (not "at rest 0.00 s
after the last push"), and a scene error names the scene once ("scene: ", not "scene:
scene: ")."""

from __future__ import annotations

import json

from ldp_core.cli import main

ONE = {
    "version": 1, "fps": 30, "frames": 8,
    "people": [{"name": "a", "mass_kg": 80, "pose": "default"}],
    "pushes": [{"person": "a", "start_frame": 1, "duration_frames": 3, "force_N": [200, 0, 0]}],
}  # fmt: skip


def predict(capsys, tmp_path, scene: dict) -> tuple[int, str, str]:
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(scene))
    status = main(["predict", str(path), "--out", str(tmp_path / "out")])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_one_person_is_one_bvh_file(capsys, tmp_path):
    status, _, err = predict(capsys, tmp_path, ONE)
    assert status == 0 and "(1 BVH file, forces.npz, summary.json)" in err, err


def test_a_bystander_who_never_moved_says_so(capsys, tmp_path):
    far = {"name": "b", "mass_kg": 70, "pose": "default", "position_m": [3.0, 0.0]}
    status, out, err = predict(capsys, tmp_path, {**ONE, "people": [*ONE["people"], far]})
    assert status == 0, err
    line = next(line for line in out.splitlines() if line.startswith("b: "))
    assert line.endswith("at rest never moved") and "after the last push" not in line, line
    assert "(2 BVH files," in err


def test_a_scene_error_names_the_scene_once(capsys, tmp_path):
    bad = {**ONE, "people": [{**ONE["people"][0], "mass_kg": -5}]}
    status, _, err = predict(capsys, tmp_path, bad)
    (line,) = err.splitlines()
    assert status == 2 and line.startswith("ldp: error: scene: people[0].mass_kg: "), line
    assert line.count("scene:") == 1, line
    assert not (tmp_path / "out").exists()
