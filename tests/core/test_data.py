"""The FZJ Push loader: folder resolution, split counts, masses, push rows."""

import numpy as np
import pytest

from ldp_core import data as data_module
from ldp_core.data import load_group_forces, load_trials, resolve_data_dir
from ldp_core.errors import DataError

README_MASSES = {
    "single": {"X05": 67.0, "X07": 89.0, "X08": 120.0, "X09": 63.0},
    "group_1": {"X05": 67.0, "X07": 89.0, "X08": 120.0, "X09": 63.0},
    "row_1": {"X05": 67.0, "X07": 89.0, "X08": 120.0, "X09": 63.0},
    "row_2": {"X09": 63.0, "X10": 68.0, "X11": 105.3, "X18": 81.0, "X19": 78.0},
    "wait_2": {"X10": 68.0, "X11": 85.8, "X16": 80.2, "X18": 104.0, "X19": 78.0},
}


def test_missing_folder_names_every_place_searched(tmp_path, monkeypatch):
    monkeypatch.delenv("LDP_DATA", raising=False)
    monkeypatch.setattr(data_module, "REPO_ROOT", tmp_path / "repo")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(DataError) as info:
        resolve_data_dir(None)
    message = str(info.value)
    assert str(tmp_path / "repo" / ".." / "shared" / "data" / "fzj_push") in message
    assert str(tmp_path / ".." / "shared" / "data" / "fzj_push") in message
    assert "LDP_DATA" in message


def test_explicit_and_env_paths_are_used_alone(tmp_path, monkeypatch):
    with pytest.raises(DataError, match="given path: .*nowhere"):
        resolve_data_dir(tmp_path / "nowhere")
    monkeypatch.setenv("LDP_DATA", str(tmp_path / "env_nowhere"))
    with pytest.raises(DataError, match="LDP_DATA: .*env_nowhere"):
        resolve_data_dir(None)
    (tmp_path / "split.json").write_text("{}")
    assert resolve_data_dir(tmp_path) == tmp_path.resolve()


def test_bad_scenario_or_split_is_a_data_error(tmp_path):
    with pytest.raises(DataError, match="scenario"):
        load_trials(tmp_path, "crowd")
    with pytest.raises(DataError, match="split"):
        load_trials(tmp_path, "single", "test")


@pytest.mark.data
@pytest.mark.parametrize(
    ("scenario", "train", "eval_", "frames_train", "frames_eval", "people"),
    [("single", 32, 13, 2194, 910, 45), ("group", 49, 14, 4441, 1173, 287)],
)
def test_split_counts(data_dir, scenario, train, eval_, frames_train, frames_eval, people):
    train_trials = load_trials(data_dir, scenario, "train")
    eval_trials = load_trials(data_dir, scenario, "eval")
    everything = load_trials(data_dir, scenario)
    assert (len(train_trials), len(eval_trials), len(everything)) == (train, eval_, train + eval_)
    assert sum(t.num_frames for t in train_trials) == frames_train
    assert sum(t.num_frames for t in eval_trials) == frames_eval
    assert sum(t.num_people for t in everything) == people
    assert {t.split for t in train_trials} == {"train"} and {t.split for t in eval_trials} == {
        "eval"
    }
    assert {t.name for t in everything} == {t.name for t in train_trials + eval_trials}


@pytest.mark.data
def test_single_trials(data_dir):
    trials = load_trials(data_dir, "single", "eval")
    first = trials[0]  # split.json: X05 eval index 1
    assert (first.setting, first.index) == ("X05", 1)
    assert first.name == "single/X05/Tue_04_p_02_w_X-05"
    assert first.files == ("single/X05/Tue_04_p_02_w_X-05.bvh",)
    assert first.push_label == "weak"
    assert first.positions.shape == (1, first.num_frames, 22, 3)
    for trial in load_trials(data_dir, "single"):
        assert trial.masses.tolist() == [README_MASSES["single"][trial.subjects[0]]]
        assert 2 <= trial.push.shape[0] <= 12 and trial.push.shape[1] == 4
        assert (
            trial.push_label
            == {"w": "weak", "m": "medium", "s": "strong"}[trial.name.split("_")[-2]]
        )
    assert [t.index for t in trials if t.setting == "X08"] == [0, 2, 9, 11]


@pytest.mark.data
def test_group_trials(data_dir):
    trials = load_trials(data_dir, "group")
    for trial in trials:
        assert trial.files[0].startswith(f"{trial.name}/0_")
        assert [f.split("/")[-1].split("_")[0] for f in trial.files] == [
            str(i) for i in range(trial.num_people)
        ]
        expected = [README_MASSES[trial.setting][s] for s in trial.subjects]
        np.testing.assert_array_equal(trial.masses, expected)
        assert trial.positions.shape == (trial.num_people, trial.num_frames, 22, 3)
        assert trial.push_label == ("medium" if trial.setting == "wait_2" else None)
    by_name = {t.name: t for t in trials}
    # The reference's two hand-corrected push durations.
    assert by_name["group/row_1/6"].push.shape == (15, 4)
    assert by_name["group/row_2/3"].push.shape == (20, 4)
    assert {t.num_people for t in trials if t.setting in ("row_2", "wait_2")} == {5}


@pytest.mark.data
def test_group_forces_start_with_the_push(data_dir):
    trial = next(t for t in load_trials(data_dir, "group", "eval") if t.setting == "row_1")
    forces = load_group_forces(data_dir, trial)
    steps = trial.num_frames - 1
    assert forces["push_series"].shape == (steps, 4)
    assert forces["interaction_force"].shape == (trial.num_people, steps, 4)
    np.testing.assert_allclose(forces["push_series"][: len(trial.push)], trial.push)
    np.testing.assert_allclose(
        forces["total_force"] - forces["individual_force"], forces["interaction_force"]
    )
    single = load_trials(data_dir, "single", "eval")[0]
    with pytest.raises(DataError, match="group"):
        load_group_forces(data_dir, single)
