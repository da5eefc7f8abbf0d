"""The ``ldp`` command: ``ldp evaluate``, ``--version``, errors, Ctrl-C, output files."""

import json
import os
import re
import signal
import stat
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import ldp_core
from ldp_core import cli
from ldp_core.bvh import read_bvh
from ldp_core.cli import main
from ldp_core.data import load_trials
from ldp_core.kinematics import motion_positions


@pytest.mark.data
def test_frozen_evaluation_writes_json_and_predictions(data_dir, tmp_path, capsys):
    out = tmp_path / "results" / "frozen.json"
    preds = tmp_path / "preds"
    argv = ["evaluate", "--data", str(data_dir), "--scenario", "group", "--baseline", "frozen"]
    old_umask = os.umask(0o027)
    try:
        code = main(argv + ["--out", str(out), "--save-predictions", str(preds), "--by-label"])
    finally:
        os.umask(old_umask)
    assert code == 0
    # Outputs follow the umask (0o666 & ~0o027), like any file the user's tools write.
    assert stat.S_IMODE(out.stat().st_mode) == 0o640
    assert {stat.S_IMODE(p.stat().st_mode) for p in preds.rglob("*.bvh")} == {0o640}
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
@pytest.mark.parametrize(
    ("model", "message"),
    [
        ("m", r"model folder \S*m does not exist"),
        (
            "models/ldp.json",
            r"expected a model folder, got the file \S*ldp\.json \(give its folder",
        ),
        ("empty", r"\S*empty is not an LDP model folder: it has no ldp\.json"),
    ],
)
def test_model_path_errors_say_what_is_wrong(data_dir, tmp_path, capsys, model, message):
    (tmp_path / "empty").mkdir()
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "ldp.json").write_text("{}")
    argv = ["evaluate", "--data", str(data_dir), "--scenario", "single"]
    assert main([*argv, "--model", str(tmp_path / model)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.match(r"ldp: error: " + message, err), err


def test_out_pointing_at_a_folder_is_refused_and_leaves_no_file(tmp_path, capsys):
    folder = tmp_path / "out"
    folder.mkdir()
    argv = ["evaluate", "--scenario", "single", "--baseline", "frozen", "--out", str(folder)]
    assert main([*argv, "--data", str(tmp_path / "none")]) == 2
    assert f"ldp: error: --out {folder} is a folder; give a file name" in capsys.readouterr().err
    assert list(folder.iterdir()) == []


def test_version_matches_the_package_metadata(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    pyproject = tomllib.loads((Path(__file__).parents[2] / "pyproject.toml").read_text())
    assert capsys.readouterr().out == f"ldp {pyproject['project']['version']}\n"
    assert ldp_core.__version__ == pyproject["project"]["version"]


def test_ctrl_c_prints_one_line_and_exits_130(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_evaluate_command", interrupted)
    assert main(["evaluate", "--scenario", "single", "--baseline", "frozen"]) == 130
    assert capsys.readouterr().err == "ldp: interrupted\n"


@pytest.mark.data
def test_sigint_during_an_evaluation(data_dir):
    """A real SIGINT while trials are being evaluated: status 130, no traceback."""
    argv = [sys.executable, "-m", "ldp_core.cli", "evaluate", "--data", str(data_dir)]
    models = Path(__file__).parents[2] / "models"
    argv += ["--scenario", "group", "--model", str(models), "--split", "all"]  # ~0.3 s a trial

    # A test run started in the background (`cmd &`, nohup) hands its children SIGINT
    # ignored, and Python keeps an ignored SIGINT ignored: give the child the default, as
    # a terminal's Ctrl-C finds it.
    def default_sigint():
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_sigint)  # fmt: skip
    lines = []
    for line in proc.stderr:
        lines.append(line)
        if line.startswith("[1/"):
            proc.send_signal(signal.SIGINT)
            break
    rest = proc.stderr.read()
    assert proc.wait(timeout=60) == 130, "".join(lines) + rest
    assert rest.endswith("ldp: interrupted\n") and "Traceback" not in rest


def test_baseline_and_model_are_exclusive():
    with pytest.raises(SystemExit) as info:
        main(["evaluate", "--scenario", "single", "--baseline", "frozen", "--model", "x"])
    assert info.value.code == 2


@pytest.mark.data
def test_the_validation_split_is_the_carve_of_the_training_split(data_dir, tmp_path):
    from ldp_core.training.splits import carve_validation

    out = tmp_path / "val.json"
    argv = ["evaluate", "--data", str(data_dir), "--scenario", "single", "--baseline", "frozen"]
    assert main([*argv, "--split", "validation", "--out", str(out)]) == 0
    results = json.loads(out.read_text())
    val = carve_validation(load_trials(data_dir, "single", "train"))[1]
    assert results["split"] == "validation" and results["num_trials"] == len(val) == 8
    val_mpjpe = json.loads(out.read_text())["metrics"]["mpjpe"]
    assert main([*argv, "--out", str(out)]) == 0  # the eval split: other trials
    assert json.loads(out.read_text())["metrics"]["mpjpe"] != val_mpjpe
