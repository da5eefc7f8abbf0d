"""Bad scene input is refused at load with one ``SceneError`` line naming the field, never a
crash, a hang or a refusal after the prediction (issue 16, "Bad input never crashes")."""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import time

import pytest

from ldp_core.bvh import read_bvh, write_bvh
from ldp_core.errors import DataError, SceneError
from ldp_core.scene import LIMITS, default_pose, default_presets, load_scene, read_presets

BASE = {
    "version": 1, "fps": 60, "frames": 30,
    "people": [{"name": "a", "mass_kg": 80, "pose": "default", "position_m": [0, 0]},
               {"name": "b", "mass_kg": 70, "pose": "default", "position_m": [0.6, 0]}],
    "pushes": [{"person": "a", "start_frame": 5, "duration_frames": 10, "force_N": [300, 0, 0]}],
}  # fmt: skip


def scene(**top) -> dict:
    data = copy.deepcopy(BASE)
    data.update(top)
    return data


def person(i: int, **fields) -> dict:
    data = copy.deepcopy(BASE)
    data["people"][i].update(fields)
    return data


def refused(data, field: str, *words: str) -> str:
    with pytest.raises(SceneError) as err:
        load_scene(data)
    text = str(err.value)
    assert "\n" not in text and field in text, text
    for word in words:
        assert word in text, text
    return text


def write_json(tmp_path, text: str):
    path = tmp_path / "scene.json"
    path.write_text(text, encoding="utf-8")
    return path


# --- JSON that the parser alone would accept or crash on -----------------------------------


def test_duplicate_keys_are_refused(tmp_path):
    text = json.dumps(BASE).replace('"mass_kg": 80', '"mass_kg": -5, "mass_kg": 80')
    with pytest.raises(SceneError, match="'mass_kg' appears twice.*'a'"):
        load_scene(write_json(tmp_path, text))


def test_deep_nesting_is_refused_not_a_recursion_error(tmp_path):
    text = json.dumps(BASE)[:-1] + ', "description": ' + "[" * 5000 + "]" * 5000 + "}"
    with pytest.raises(SceneError, match="nested more than"):
        load_scene(write_json(tmp_path, text))
    text = json.dumps(BASE)[:-1] + ', "description": ' + "[" * 200 + "]" * 200 + "}"
    with pytest.raises(SceneError, match="nested more than"):
        load_scene(write_json(tmp_path, text))


def test_huge_integers_are_refused_not_a_value_error(tmp_path):
    text = json.dumps(BASE).replace('"frames": 30', '"frames": ' + "9" * 5000)
    with pytest.raises(SceneError, match="5000 digits"):
        load_scene(write_json(tmp_path, text))
    refused(person(0, mass_kg=10**400), "people[0].mass_kg", "finite")
    refused(scene(friction=10**400), "friction")


def test_an_unknown_key_names_the_one_meant():
    refused(person(0, masss=80), "people[0]", "unknown key 'masss'", "did you mean 'mass_kg'?")
    text = refused(scene(zzzz=1), "scene", "unknown key 'zzzz'", "allowed: [")
    assert "did you mean" not in text  # nothing close: no guess


def test_version_true_is_refused():
    refused(scene(version=True), "version")
    refused(scene(version=1.0), "version")


def test_a_folder_or_a_device_as_the_scene_says_what_it_is(tmp_path):
    with pytest.raises(SceneError, match="is a folder"):
        load_scene(tmp_path)
    if os.path.exists("/dev/zero"):
        with pytest.raises(SceneError, match="not a regular file"):
            load_scene("/dev/zero")


# --- numbers the physics cannot honour ------------------------------------------------------


def test_tiny_mass_is_refused_not_a_math_error():
    refused(person(0, mass_kg=5e-324), "people[0].mass_kg", f">= {LIMITS.min_mass_kg:g}")
    refused(person(1, mass_kg=LIMITS.max_mass_kg + 1), "people[1].mass_kg")


def test_positions_far_away_are_refused():
    refused(person(0, position_m=[1e308, 0]), "people[0].position_m[0]", "within")
    refused(person(1, position_m=[0, -2e4]), "people[1].position_m[1]")


def test_friction_outside_the_honoured_range():
    refused(scene(friction=LIMITS.max_friction * 1.5), "friction", f"<= {LIMITS.max_friction:g}")
    refused(scene(friction=LIMITS.min_friction / 10), "friction")


def test_people_too_close_for_the_physics():
    spacing = 0.5 * (LIMITS.min_hip_distance_m + 0.15)
    refused(person(1, position_m=[spacing, 0]), "position_m", "overlap")


def test_stacked_presets_are_refused_by_their_summed_impulse():
    push = {"person": "a", "start_frame": 5, "duration_frames": 10, "preset": "strong"}
    presets = default_presets()  # the shipped models' presets: force levels or impulses
    if "force_N" in presets:
        impulse = presets["force_N"]["strong"] * 10 / 60
    else:
        impulse = presets["impulse_Ns"]["strong"]
    stack = int(min(LIMITS.max_delta_v_m_s * 80, LIMITS.max_impulse_ns) / impulse) + 1
    refused(scene(pushes=[push] * stack), "pushes[0]", "'a'", "m/s")
    load_scene(scene(pushes=[push] * (stack - 1)))


def test_one_long_strong_push_is_refused_by_its_impulse():
    force = LIMITS.max_delta_v_m_s * 80 / (25 / 60) * 1.01
    push = {"person": "a", "start_frame": 2, "duration_frames": 25, "force_N": [force, 0, 0]}
    refused(scene(pushes=[push]), "pushes[0]", "N·s")


def test_overlapping_pushes_are_refused_by_their_summed_force():
    half = 0.6 * LIMITS.max_force_n
    push = {"person": "b", "start_frame": 5, "duration_frames": 1, "force_N": [0, half, 0]}
    no_impulse_limit = dataclasses.replace(LIMITS, max_impulse_ns=1e9, max_delta_v_m_s=1e9)
    with pytest.raises(SceneError, match="pushes\\[0\\]: .* at once"):
        load_scene(scene(pushes=[push, dict(push, start_frame=5)]), limits=no_impulse_limit)
    load_scene(scene(pushes=[push, dict(push, start_frame=6)]), limits=no_impulse_limit)


def test_a_single_push_above_the_force_limit():
    force = [LIMITS.max_force_n * 1.01, 0, 0]
    push = {"person": "b", "start_frame": 5, "duration_frames": 1, "force_N": force}
    refused(scene(pushes=[push]), "pushes[0].force_N", "stronger than")


def test_generalized_rows_are_bounded():
    row = [LIMITS.max_force_n * 2, 0, 0, 0]
    refused(scene(pushes=[{"person": "a", "start_frame": 0, "generalized": [row]}]),
            "pushes[0].generalized[0]", "force")  # fmt: skip
    row = [0, 0, LIMITS.max_torque_nm * 2, 0]
    refused(scene(pushes=[{"person": "a", "start_frame": 0, "generalized": [[0] * 4, row]}]),
            "pushes[0].generalized[1]", "torque")  # fmt: skip


# --- names become file names ----------------------------------------------------------------


@pytest.mark.parametrize(
    "name",
    ["a\\b", "c:d", "e/f", "CON", "nul", "Com1", "lpt9.take2", ".", "..", ".hidden", "x.", "x ",
     " y", "tab\there", "nul\x00byte", "lone\ud800surrogate", "\U0001f600" * 51, "q?", "<>", ""],
)  # fmt: skip
def test_names_that_are_not_safe_file_names_are_refused_with_the_rule(name):
    refused(person(1, name=name), "people[1].name", "Windows device name")


def test_names_that_are_safe_everywhere_load():
    for name in ("Zoë", "back row 2", "p-01_a", "名前", "\U0001f600" * 50, "con-artist"):
        assert load_scene(person(1, name=name)).names[1] == name


def test_names_equal_but_for_case_are_refused():
    refused(person(1, name="A"), "people[1].name", "same file name as 'a'")


def test_duplicate_name_check_is_linear(monkeypatch):
    import ldp_core.scene as scene_module

    pose = default_pose()
    monkeypatch.setattr(
        scene_module,
        "_load_person",
        lambda obj, i, base, limits: scene_module.Person(obj["name"], 70.0, pose),
    )
    monkeypatch.setattr(scene_module, "_check_overlap", lambda people, limits: None)
    people = [{"name": f"p{i}"} for i in range(50_000)]  # fmt: skip
    start = time.perf_counter()
    load_scene({"version": 1, "fps": 60, "frames": 2, "people": people})
    assert time.perf_counter() - start < 5  # the O(N²) check: minutes
    people[-1]["name"] = "P7"
    refused({"version": 1, "fps": 60, "frames": 2, "people": people}, "people[49999].name")


def test_presets_are_read_once(monkeypatch):
    import ldp_core.predict as predict
    from ldp_core.scene import Push

    read_presets()
    calls = []
    original = type(predict.PRESETS_FILE).read_text

    def counting(self, *args, **kwargs):
        calls.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(type(predict.PRESETS_FILE), "read_text", counting)
    push = Push("a", 0, 10, preset="strong", direction_deg=0.0, height_m=1.3)
    for _ in range(100):
        predict.preset_force(push, 60)
    assert predict.load_presets()["impulse_Ns"]["strong"] > 0
    assert calls == []


# --- BVH poses ------------------------------------------------------------------------------


def bvh_person(tmp_path, motion=None, name="pose.bvh") -> dict:
    write_bvh(tmp_path / name, motion or default_pose())
    return person(0, pose={"bvh": str(tmp_path / name)})


def shifted(dz: float):
    body = default_pose()
    return type(body)(body.offsets, body.root_positions + [0, 0, dz], body.rotations)


@pytest.mark.parametrize("dz", [-5.0, 100.0, 0.5, -0.4])
def test_a_bvh_pose_far_from_the_floor_is_refused(tmp_path, dz):
    refused(bvh_person(tmp_path, shifted(dz)), "people[0].pose", "from the floor")


def test_a_bvh_pose_near_the_floor_loads(tmp_path):
    load_scene(bvh_person(tmp_path, shifted(0.2)))


@pytest.mark.parametrize("seconds", ["2.5", "0", "-1", "1e300"])
def test_bvh_frame_time_out_of_range_is_refused(tmp_path, seconds):
    data = bvh_person(tmp_path)
    path = tmp_path / "pose.bvh"
    text = path.read_text().replace("Frame Time: 0.016667", f"Frame Time: {seconds}")
    path.write_text(text)
    with pytest.raises(DataError, match="frame time"):
        read_bvh(path)
    refused(data, "people[0].pose.bvh", "frame time")


def test_a_folder_or_a_device_as_the_bvh_says_what_it_is(tmp_path):
    (tmp_path / "dir.bvh").mkdir()
    refused(person(0, pose={"bvh": str(tmp_path / "dir.bvh")}), "people[0].pose.bvh", "a folder")
    if os.path.exists("/dev/zero"):
        refused(person(0, pose={"bvh": "/dev/zero"}), "people[0].pose.bvh", "not a regular file")


def test_a_too_long_bvh_path_is_refused_not_an_os_error():
    refused(person(0, pose={"bvh": "x" * 5000 + ".bvh"}), "people[0].pose.bvh", "cannot read")
    refused(person(0, pose={"bvh": "a\x00b.bvh"}), "people[0].pose.bvh", "NUL")


def test_huge_integers_in_a_dict_are_refused_with_their_size():
    refused(scene(frames=10**5000), "frames", "about 5001 digits")
    refused(scene(seed=-(10**400)), "seed", "digits")


@pytest.mark.parametrize("scale", [0.8, 1.2])
def test_a_body_outside_the_honoured_stature_is_refused(scale):
    body = default_pose()
    tall = LIMITS.min_height_m * scale if scale < 1 else LIMITS.max_height_m * scale
    pos_scale = tall / 1.563  # the shipped body's head joint above its lowest joint
    small = type(body)(body.offsets * pos_scale, body.root_positions * pos_scale, body.rotations)
    refused(person(0, pose=small), "people[0].pose", "tall")


def test_overlap_names_the_later_person():
    data = copy.deepcopy(BASE)
    data["people"].append({"name": "c", "mass_kg": 70, "pose": "default",
                           "position_m": [0.6 + 0.5 * LIMITS.min_hip_distance_m, 0]})  # fmt: skip
    refused(data, "people[2].position_m", "'b' and 'c' overlap")
