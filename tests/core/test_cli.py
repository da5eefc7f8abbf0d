"""The ``ldp evaluate`` command."""

import json

import numpy as np
import pytest

from ldp_core.bvh import read_bvh
from ldp_core.cli import main
from ldp_core.data import load_trials
from ldp_core.kinematics import motion_positions


@pytest.mark.data
def test_frozen_evaluation_writes_json_and_predictions(data_dir, tmp_path, capsys):
    out = tmp_path / "results" / "frozen.json"
    preds = tmp_path / "preds"
    argv = ["evaluate", "--data", str(data_dir), "--scenario", "group", "--baseline", "frozen"]
    code = main(argv + ["--out", str(out), "--save-predictions", str(preds), "--by-label"])
    assert code == 0
    captured = capsys.readouterr()
    assert "MPJPE m" in captured.out and "medium" in captured.out
    assert "[14/14]" in captured.err

    results = json.loads(out.read_text())
    assert results["predictor"] == "baseline:frozen" and results["split"] == "eval"
    assert results["metrics"]["mpjpe"] == pytest.approx(0.215, abs=0.002)
    assert results["num_trials"] == 14

    trials = load_trials(data_dir, "group", "eval")
    written = sorted(p.relative_to(preds).as_posix() for p in preds.rglob("*") if p.is_file())
    assert written == sorted(f for t in trials for f in t.files)
    trial = trials[0]
    back = read_bvh(preds / trial.files[1])  # e.g. preds/group/group_1/2/1_X-..bvh
    positions = motion_positions(back)
    assert back.num_frames == trial.num_frames
    np.testing.assert_allclose(
        positions, np.repeat(trial.positions[1, :1], trial.num_frames, 0), atol=1e-5
    )


def test_user_errors_exit_with_status_2_without_traceback(tmp_path, capsys):
    code = main(
        [
            "evaluate",
            "--data",
            str(tmp_path / "none"),
            "--scenario",
            "single",
            "--baseline",
            "frozen",
        ]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("ldp: error: FZJ Push data folder not found")
    assert "Traceback" not in err


@pytest.mark.data
def test_missing_model_is_a_clear_error(data_dir, tmp_path, capsys):
    code = main(
        [
            "evaluate",
            "--data",
            str(data_dir),
            "--scenario",
            "single",
            "--model",
            str(tmp_path / "m"),
        ]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("ldp: error:") and "Traceback" not in err


def test_baseline_and_model_are_exclusive():
    with pytest.raises(SystemExit) as info:
        main(["evaluate", "--scenario", "single", "--baseline", "frozen", "--model", "x"])
    assert info.value.code == 2
