"""``ldp predict --out`` never loses anything of the user's (issue 16): only an earlier ldp
output is replaced, ``--out`` is checked before any work, an interrupt or SIGTERM leaves no
temporary folder and never strands the old folder, dead runs' leftovers are cleaned, two
writers of one folder end with one complete folder, and nothing of a failed run remains."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from ldp_core.bvh import Motion
from ldp_core.cli import main
from ldp_core.errors import LDPError
from ldp_core.predict import ScenePredictor
from ldp_core.predict_io import MARKER, reserve_output, write_outputs
from ldp_core.scene import load_scene

SCENE = {
    "version": 1, "fps": 30, "frames": 12,
    "people": [{"name": "a", "mass_kg": 80, "pose": "default", "position_m": [0, 0]},
               {"name": "b", "mass_kg": 70, "pose": "default", "position_m": [0.6, 0]}],
    "pushes": [{"person": "a", "start_frame": 1, "duration_frames": 3, "force_N": [300, 0, 0]}],
}  # fmt: skip
OUTPUTS = [MARKER, "a.bvh", "b.bvh", "forces.npz", "summary.json"]


@pytest.fixture(scope="module")
def prediction():
    return ScenePredictor().predict(load_scene(SCENE))


@pytest.fixture
def scene_file(tmp_path):
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(SCENE))
    return path


def run(capsys, *args) -> tuple[int, str]:
    status = main(["predict", *map(str, args)])
    err = capsys.readouterr().err
    return status, err


def one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if not line.startswith("[predict]")]
    assert len(lines) == 1 and lines[0].startswith("ldp: error: "), err
    return lines[0]


def dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def contents(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() if p.is_file() else None
            for p in sorted(folder.rglob("*"))}  # fmt: skip


def test_every_output_folder_carries_the_marker(prediction, tmp_path):
    out = write_outputs(prediction, tmp_path / "shot")
    assert sorted(p.name for p in out.iterdir()) == sorted(OUTPUTS)
    marker = json.loads((out / MARKER).read_text())
    assert marker["tool"] == "ldp predict" and sorted(marker["files"]) == sorted(OUTPUTS[1:])


def test_overwrite_refuses_a_folder_ldp_did_not_write(scene_file, tmp_path, capsys):
    mine = tmp_path / "mine"
    (mine / "sub").mkdir(parents=True)
    (mine / "notes.txt").write_text("keep me")
    (mine / "sub" / "x.bvh").write_text("mine too")
    before = contents(mine)
    status, err = run(capsys, scene_file, "--out", mine, "--overwrite")
    assert status == 2 and "not an ldp output folder" in one_error_line(err)
    assert contents(mine) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "scene.json"]


@pytest.mark.parametrize("marker", ["[1]", "7", "null", '"ldp predict"', "{", '{"tool": 1}'])
def test_a_marker_file_ldp_did_not_write_is_refused_not_a_traceback(
    scene_file, tmp_path, capsys, marker
):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / MARKER).write_text(marker)  # a file of that name, written by something else
    before = contents(mine)
    status, err = run(capsys, scene_file, "--out", mine, "--overwrite")
    assert status == 2 and "not an ldp output folder" in one_error_line(err)
    assert contents(mine) == before


def test_overwrite_refuses_an_ldp_folder_holding_other_files(scene_file, tmp_path, capsys):
    out = tmp_path / "shot"
    assert run(capsys, scene_file, "--out", out)[0] == 0
    (out / "notes.txt").write_text("keep me")
    before = contents(out)
    status, err = run(capsys, scene_file, "--out", out, "--overwrite")
    assert status == 2 and "notes.txt" in one_error_line(err)
    assert contents(out) == before


def test_overwrite_replaces_an_earlier_output(scene_file, tmp_path, capsys):
    out = tmp_path / "shot"
    assert run(capsys, scene_file, "--out", out)[0] == 0
    (out / "summary.json").write_text("stale")
    assert run(capsys, scene_file, "--out", out, "--overwrite")[0] == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(OUTPUTS)
    assert (out / "summary.json").read_text() != "stale"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.json", "shot"]


@pytest.mark.parametrize("out", [".", "..", "./", "sub/..", "/"])
def test_out_that_names_no_folder_of_its_own_is_refused_before_any_work(
    tmp_path, capsys, monkeypatch, out
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    before = contents(tmp_path)
    # the scene does not exist: the --out check has to come first
    status, err = run(capsys, "missing.json", "--out", out, "--overwrite")
    assert status == 2 and "--out" in one_error_line(err)
    assert contents(tmp_path) == before


def test_scene_from_trial_does_not_overwrite_without_overwrite(tmp_path, capsys):
    target = tmp_path / "scene.json"
    target.write_text("mine")
    status = main(["scene-from-trial", "--trial", "single/x", "--out", str(target)])
    err = capsys.readouterr().err
    assert status == 2 and "exists (use --overwrite" in one_error_line(err)
    assert target.read_text() == "mine"


def test_a_failed_run_leaves_no_parent_folders(prediction, tmp_path, monkeypatch):
    import ldp_core.predict_io as io

    def disk_full(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(io, "write_bvh", disk_full)
    with pytest.raises(OSError, match="disk full"):
        write_outputs(prediction, tmp_path / "a" / "b" / "shot")
    assert list(tmp_path.iterdir()) == []


def test_the_guard_refuses_unbounded_motion_naming_the_person(prediction, tmp_path):
    sunk = prediction.motions["b"]
    sunk = Motion(sunk.offsets, sunk.root_positions - [0, 0, 0.5], sunk.rotations,
                  frame_time=sunk.frame_time)  # fmt: skip
    bad = dataclasses.replace(prediction, motions={**prediction.motions, "b": sunk})
    with pytest.raises(LDPError, match="prediction of 'b': a joint is .* under the floor"):
        write_outputs(bad, tmp_path / "x" / "shot")
    fast = prediction.motions["a"]
    root = fast.root_positions.copy()
    root[5:, 0] += 2.0
    fast = Motion(fast.offsets, root, fast.rotations, frame_time=fast.frame_time)
    bad = dataclasses.replace(prediction, motions={**prediction.motions, "a": fast})
    with pytest.raises(LDPError, match="prediction of 'a': the hip moves at"):
        write_outputs(bad, tmp_path / "shot")
    assert list(tmp_path.iterdir()) == []


def test_an_interrupt_between_the_renames_gives_the_old_folder_back(
    prediction, tmp_path, monkeypatch
):
    out = write_outputs(prediction, tmp_path / "shot")
    before = contents(out)
    original = Path.rename

    def interrupted(self, target):
        if Path(target) == out and ".tmp-" in self.name:
            raise KeyboardInterrupt
        return original(self, target)

    monkeypatch.setattr(Path, "rename", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_outputs(prediction, out, overwrite=True)
    assert contents(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shot"]


def test_a_stranded_backup_of_a_dead_run_is_given_back(prediction, tmp_path):
    out = write_outputs(prediction, tmp_path / "shot")
    before = contents(out)
    backup = tmp_path / f".shot.old-{dead_pid()}"
    out.rename(backup)  # the state a run killed between its two renames leaves
    stale = tmp_path / f".shot.tmp-{dead_pid()}-0a1b"
    stale.mkdir()
    (stale / "a.bvh").write_text("half")
    with pytest.raises(LDPError, match="exists and is not empty"):
        write_outputs(prediction, out)
    assert contents(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shot"]


def test_a_second_writer_of_the_same_folder_is_refused_with_one_line(scene_file, tmp_path, capsys):
    out = tmp_path / "shot"
    with reserve_output(out):
        status, err = run(capsys, scene_file, "--out", out)
    assert status == 2 and f"process {os.getpid()} is writing it" in one_error_line(err)
    assert not out.exists()
    assert run(capsys, scene_file, "--out", out)[0] == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.json", "shot"]


def test_concurrent_writers_end_with_one_complete_folder(prediction, tmp_path):
    out = tmp_path / "shot"
    write_outputs(prediction, out)
    results: list = []

    def writer():
        try:
            for _ in range(3):
                write_outputs(prediction, out, overwrite=True)
            results.append("ok")
        except LDPError as exc:
            results.append(str(exc))

    threads = [threading.Thread(target=writer) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert all(r == "ok" or "is writing it right now" in r for r in results), results
    assert sorted(p.name for p in out.iterdir()) == sorted(OUTPUTS)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shot"]


def test_sigterm_is_handled_like_ctrl_c_and_leaves_nothing(tmp_path):
    people = [{"name": f"p{i}", "mass_kg": 70, "pose": "default",
               "position_m": [0.5 * (i % 10), 0.5 * (i // 10)]} for i in range(40)]  # fmt: skip
    scene = {"version": 1, "fps": 60, "frames": 600, "people": people,
             "pushes": [{"person": "p0", "start_frame": 2, "duration_frames": 10,
                         "preset": "strong"}]}  # fmt: skip
    path = tmp_path / "big.json"
    path.write_text(json.dumps(scene))
    out = tmp_path / "deep" / "er" / "shot"
    child = subprocess.Popen(
        [sys.executable, "-m", "ldp_core.cli", "predict", str(path), "--out", str(out)],
        stderr=subprocess.PIPE, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"},
    )  # fmt: skip
    assert child.stderr.readline().startswith("[predict]")  # working
    time.sleep(0.5)
    child.send_signal(signal.SIGTERM)
    err = child.stderr.read()
    assert child.wait(timeout=60) == 143, err
    assert err.strip().splitlines()[-1] == "ldp: terminated" and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.json"]
