"""``ldp predict`` progress never stalls (issue 16): the prediction reports every restored
frame (tests/core/test_body_stage.py), and writing the files and drawing the ``--plot``
pictures report after every file and every picture stage, so no stretch of work is silent."""

from __future__ import annotations

import importlib.util
import json
import re

import pytest

from ldp_core.cli import main
from ldp_core.predict import ScenePredictor
from ldp_core.predict_io import write_outputs
from ldp_core.scene import load_scene

NAMES = [f"p{k}" for k in range(6)]
SCENE = {
    "version": 1, "fps": 30, "frames": 10,
    "people": [{"name": n, "mass_kg": 70, "pose": "default", "position_m": [0.7 * k, 0]}
               for k, n in enumerate(NAMES)],
    "pushes": [{"person": "p0", "start_frame": 1, "duration_frames": 3, "preset": "medium",
                "direction_deg": 0}],
}  # fmt: skip
HAVE_MATPLOTLIB = importlib.util.find_spec("matplotlib") is not None


@pytest.fixture(scope="module")
def prediction():
    return ScenePredictor().predict(load_scene(SCENE))


def _stages(calls):
    out: dict[str, list[tuple[int, int]]] = {}
    for stage, done, total in calls:
        out.setdefault(stage, []).append((done, total))
    return out


def test_writing_reports_after_every_file(prediction, tmp_path):
    calls = []
    write_outputs(prediction, tmp_path / "out", progress=lambda *c: calls.append(c))
    count = len(NAMES) + 2  # the BVHs, forces.npz, summary.json
    assert _stages(calls) == {"write": [(k, count) for k in range(1, count + 1)]}


@pytest.mark.skipif(not HAVE_MATPLOTLIB, reason="needs matplotlib (the plots extra)")
def test_every_picture_stage_is_reported_and_each_ends_at_its_total(prediction, tmp_path):
    calls = []
    write_outputs(prediction, tmp_path / "out", plot=True, progress=lambda *c: calls.append(c))
    stages = _stages(calls)
    assert list(stages) == ["write", "forces.png", "preview.png"]
    for reports in stages.values():
        done = [d for d, _ in reports]
        assert done == list(range(1, len(done) + 1)) and done[-1] == reports[-1][1]
    assert len(stages["preview.png"]) >= 3  # people, snapshots, layout, save


@pytest.mark.skipif(not HAVE_MATPLOTLIB, reason="needs matplotlib (the plots extra)")
def test_the_cli_prints_each_stage_through_to_its_end(tmp_path, capsys):
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps(SCENE))
    assert main(["predict", str(scene), "--out", str(tmp_path / "out"), "--plot"]) == 0
    err = capsys.readouterr().err
    last = {}
    for stage, pct in re.findall(r"^\[([\w.]+)\]\s+(\d+)% \(\d+/\d+\)$", err, re.M):
        last[stage] = int(pct)
    assert last == {"predict": 100, "write": 100, "forces.png": 100, "preview.png": 100}, err
