"""Scene files v1: validation errors name the field, placement of poses, the CLI refuses bad
scenes with exit code 2 and writes nothing."""

import copy
import json
import math

import numpy as np
import pytest

from ldp_core.bvh import read_bvh, write_bvh
from ldp_core.cli import main
from ldp_core.errors import SceneError
from ldp_core.kinematics import motion_positions
from ldp_core.physics.frames import heading_from_pose
from ldp_core.scene import SCHEMA, default_pose, load_scene

BASE = {
    "version": 1, "fps": 60, "frames": 60, "seed": 0, "friction": None,
    "people": [
        {"name": "a", "mass_kg": 80, "pose": "default", "position_m": [0, 0], "heading_deg": 0},
        {"name": "b", "mass_kg": 70, "pose": "default", "position_m": [0.6, 0], "heading_deg": 0},
    ],
    "pushes": [{"person": "a", "start_frame": 5, "duration_frames": 10, "force_N": [300, 0, 0],
                "height_m": 1.3}],
}  # fmt: skip


def scene_with(path: str, value):
    """BASE with the value at a dotted path replaced (e.g. 'people.0.mass_kg')."""
    scene = copy.deepcopy(BASE)
    keys = path.split(".")
    target = scene
    for k in keys[:-1]:
        target = target[int(k)] if k.isdigit() else target[k]
    last = keys[-1]
    target[int(last) if last.isdigit() else last] = value
    return scene


BAD = [
    ("pushes.0.person", "zoe", "pushes[0].person"),
    ("people.0.mass_kg", 0, "people[0].mass_kg"),
    ("people.1.mass_kg", -5, "people[1].mass_kg"),
    ("people.0.mass_kg", float("nan"), "people[0].mass_kg"),
    ("people.0.position_m", [float("nan"), 0], "people[0].position_m[0]"),
    ("pushes.0.force_N", [float("nan"), 0, 0], "pushes[0].force_N[0]"),
    ("frames", 0, "frames"),
    ("frames", -3, "frames"),
    ("fps", 29, "fps"),
    ("people.1.position_m", [0.05, 0.0], "overlap"),
    ("version", 2, "version"),
    ("pushes.0.start_frame", 60, "pushes[0].start_frame"),
    ("pushes.0.duration_frames", 100, "pushes[0].duration_frames"),
    ("people.1.name", "a", "people[1].name"),
    ("people.0.pose", {"bvh": "missing.bvh"}, "file not found"),
    ("people.0.pose", "standing", "people[0].pose"),
    ("pushes.0.preset", "strong", "exactly one of"),
    ("people.0.heading", 90, "unknown key 'heading'"),
]


@pytest.mark.parametrize(("path", "value", "named"), BAD, ids=[b[0] + "=" + str(b[1]) for b in BAD])
def test_bad_scene_raises_scene_error_naming_the_field(path, value, named):
    with pytest.raises(SceneError, match="scene: ") as err:
        load_scene(scene_with(path, value))
    assert named in str(err.value)


def test_wrong_hierarchy_bvh_is_refused_naming_the_file(tmp_path):
    good = tmp_path / "good.bvh"
    write_bvh(good, default_pose())
    text = good.read_text().replace("joint_7", "joint_x7", 1)
    bad = tmp_path / "bad.bvh"
    bad.write_text(text)
    scene = scene_with("people.0.pose", {"bvh": "bad.bvh", "frame": 0})
    with pytest.raises(SceneError, match=r"people\[0\]\.pose\.bvh.*bad\.bvh"):
        load_scene(scene, base_dir=tmp_path)
    ok = load_scene(scene_with("people.0.pose", {"bvh": "good.bvh"}), base_dir=tmp_path)
    assert np.allclose(
        motion_positions(ok.people[0].pose), motion_positions(default_pose()), atol=1e-5
    )


def test_relative_bvh_paths_resolve_against_the_scene_file(tmp_path):
    sub = tmp_path / "shots"
    sub.mkdir()
    write_bvh(tmp_path / "body.bvh", default_pose(1.7))
    scene = scene_with("people.0.pose", {"bvh": "../body.bvh", "frame": 0})
    (sub / "s.json").write_text(json.dumps(scene))
    loaded = load_scene(sub / "s.json")
    head = motion_positions(loaded.people[0].pose)[0, 5, 2]
    assert head == pytest.approx(1.7, abs=1e-4)


def test_heading_turns_about_the_hip_and_position_moves_the_hip():
    scene = scene_with("people.1.heading_deg", 90.0)
    scene["people"][1]["position_m"] = [2.0, -1.0]
    b = load_scene(scene).people[1].pose
    pos = motion_positions(b)[0]
    assert pos[0, :2] == pytest.approx([2.0, -1.0], abs=1e-12)
    assert math.degrees(float(heading_from_pose(pos))) == pytest.approx(90.0, abs=1e-6)
    ref = motion_positions(default_pose())[0]
    # the shape is the default body's, turned by 90° (x → y)
    rel, rel_ref = pos - pos[0], ref - ref[0]
    assert np.allclose(rel[:, 0], -rel_ref[:, 1], atol=1e-9)
    assert np.allclose(rel[:, 1], rel_ref[:, 0], atol=1e-9)
    assert np.allclose(rel[:, 2], rel_ref[:, 2], atol=1e-9)


def test_default_pose_height_scales_the_body():
    tall = motion_positions(default_pose(1.9))[0]
    assert tall[5, 2] == pytest.approx(1.9, abs=1e-9)
    assert min(tall[17, 2], tall[21, 2]) > 0.0
    with pytest.raises(SceneError, match="height_m"):
        default_pose(0.2)


def test_examples_and_schema_agree():
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(SCHEMA.read_text())
    from pathlib import Path

    examples = sorted((Path(__file__).resolve().parents[2] / "examples").glob("*.json"))
    assert len(examples) >= 10
    for path in examples:
        data = json.loads(path.read_text())
        jsonschema.validate(data, schema)
        load_scene(path)
    for path, value, _ in BAD:
        if path in ("people.0.heading", "fps", "version", "frames", "pushes.0.preset"):
            with pytest.raises(jsonschema.ValidationError):
                jsonschema.validate(scene_with(path, value), schema)


@pytest.mark.parametrize(("path", "value", "named"), BAD[:11])
def test_cli_refuses_bad_scenes_with_exit_2_and_writes_nothing(
    tmp_path, capsys, path, value, named
):
    scene_file = tmp_path / "scene.json"
    scene_file.write_text(json.dumps(scene_with(path, value)))
    out = tmp_path / "out"
    assert main(["predict", str(scene_file), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ldp: error: scene: ") and named in err[0]
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.json"]


def test_cli_missing_scene_file(tmp_path, capsys):
    assert main(["predict", str(tmp_path / "nope.json"), "--out", str(tmp_path / "o")]) == 2
    assert "file not found" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_generalized_rows_are_validated():
    scene = copy.deepcopy(BASE)
    scene["pushes"] = [{"person": "a", "start_frame": 0, "generalized": [[1, 2, 3]]}]
    with pytest.raises(SceneError, match=r"generalized\[0\]"):
        load_scene(scene)
    scene["pushes"] = [{"person": "a", "start_frame": 0, "generalized": [[1, 2, 3, 4]],
                        "duration_frames": 3}]  # fmt: skip
    with pytest.raises(SceneError, match="duration_frames"):
        load_scene(scene)


def test_bvh_frame_index_out_of_range(tmp_path):
    write_bvh(tmp_path / "b.bvh", default_pose())
    with pytest.raises(SceneError, match=r"pose\.frame"):
        load_scene(scene_with("people.0.pose", {"bvh": "b.bvh", "frame": 5}), base_dir=tmp_path)
    assert read_bvh(tmp_path / "b.bvh").num_frames == 1


def test_farm_check_accepts_armature_people_and_still_checks_the_rest(tmp_path):
    from ldp_core.scene import check_scene_file

    scene = copy.deepcopy(BASE)
    scene["people"][0] = {"name": "a", "mass_kg": 80, "armature": "Rig.001"}
    path = tmp_path / "s.json"
    path.write_text(json.dumps(scene))
    check_scene_file(path)
    scene["people"][0]["mass_kg"] = 0
    path.write_text(json.dumps(scene))
    with pytest.raises(SceneError, match=r"people\[0\]\.mass_kg"):
        check_scene_file(path)
    with pytest.raises(SceneError, match="unknown key 'armature'"):
        load_scene(scene_with("people.0.armature", "Rig"))
