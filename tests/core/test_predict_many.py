"""``ScenePredictor.predict_many`` and ``threads``: the same bits as predicting each scene alone
on one thread; and the benchmark script in its smoke mode."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ldp_core.crowd import crowd_scene
from ldp_core.errors import LDPError
from ldp_core.predict import ScenePredictor
from ldp_core.scene import load_scene

from ._synthetic import load_script


def _scene(people: int, fps: int = 60, frames: int = 40, seed: int = 0, **extra) -> dict:
    scene = crowd_scene(people, frames, seed=seed)
    scene["fps"] = fps
    if fps != 60:  # the pushes count scene frames
        for push in scene["pushes"]:
            push["start_frame"], push["duration_frames"] = 3, 4
    scene.update(extra)
    return scene


def _protocol_scene() -> dict:
    """Dataset-protocol scene: generalized rows replace the other forces (LSTM on)."""
    scene = _scene(3, frames=30, seed=2)
    rows = [[250.0, 20.0, 150.0, -10.0]] * 8
    scene["pushes"] = [{"person": "p00000", "start_frame": 2, "generalized": rows}]
    return scene


def _same(a, b) -> None:
    assert a.names == b.names
    for name in a.names:
        ma, mb = a.motions[name], b.motions[name]
        np.testing.assert_array_equal(ma.rotations, mb.rotations)
        np.testing.assert_array_equal(ma.root_positions, mb.root_positions)
        assert ma.frame_time == mb.frame_time
    for key in ("q", "qd", "rod", "heading", "cart_height"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    assert set(a.forces) == set(b.forces)
    for key in a.forces:
        np.testing.assert_array_equal(a.forces[key], b.forces[key])
    assert a.protocol == b.protocol


@pytest.fixture(scope="module")
def scenes():
    return [
        load_scene(_scene(14, seed=1)),
        load_scene(_scene(1, frames=25, seed=3)),
        load_scene(_scene(6, fps=24, frames=20, seed=4)),
        load_scene(_protocol_scene()),
        load_scene(_scene(5, seed=5, friction=110.0)),
        load_scene(_scene(9, frames=55, seed=6)),
    ]


@pytest.fixture(scope="module")
def alone(scenes):
    predictor = ScenePredictor()
    return [predictor.predict(scene) for scene in scenes]


def test_predict_many_equals_predicting_each_scene_alone(scenes, alone):
    together = ScenePredictor().predict_many(scenes)
    assert len(together) == len(scenes)
    for a, b in zip(together, alone, strict=True):
        _same(a, b)
    # the batch really interacts inside scenes and moves people
    moved = alone[0].hip_path()[:, -1, :2] - alone[0].hip_path()[:, 0, :2]
    assert np.abs(moved).max() > 0.05
    assert np.abs(alone[0].forces["interaction"]).max() > 1.0


def test_two_threads_give_the_same_bits(scenes, alone):
    two = ScenePredictor(threads=2)
    for scene, a in zip(scenes[:1] + scenes[5:], alone[:1] + alone[5:], strict=True):
        _same(two.predict(scene), a)
    for a, b in zip(two.predict_many(scenes), alone, strict=True):
        _same(a, b)


@pytest.mark.parametrize("threads", [0, -1, 1.5, True])
def test_threads_must_be_a_positive_integer(threads):
    with pytest.raises(LDPError, match="threads"):
        ScenePredictor(threads=threads)


def test_predict_many_of_nothing_is_empty():
    assert ScenePredictor().predict_many([]) == []


def test_bench_smoke_writes_its_report_and_keeps_the_bake_section(tmp_path):
    pytest.importorskip("matplotlib")  # the plot (extra ``plots``)
    bench = load_script("bench/bench")
    (tmp_path / "PERFORMANCE.md").write_text(
        "# Performance\n\nold text\n\n## Blender bake\n\nbake numbers 1.23 s\n"
    )
    assert bench.main(["--smoke", "--json", str(tmp_path / "perf.json"), "--docs",
                       "--out-dir", str(tmp_path)]) == 0  # fmt: skip
    report = json.loads((tmp_path / "perf.json").read_text())
    assert [r["people"] for r in report["results"]] == [1, 13, 60]
    for row in report["summary"].values():
        assert row["whole"] > 0 and row["physics"] > 0 and row["lower_decoder"] > 0
    threads = [r for r in report["results"] if "threads2" in r]
    assert len(threads) == 1 and threads[0]["threads2"]["identical"] is True
    assert [p["people"] for p in report["process"]] == [13]  # the timed crowds among N
    assert len(report["process"][0]["seconds"]) == 1
    page = (tmp_path / "PERFORMANCE.md").read_text()
    assert "## Targets" in page and "| 60 |" in page and "old text" not in page
    assert page.rstrip().endswith("## Blender bake\n\nbake numbers 1.23 s")
    assert (tmp_path / "img" / "performance.png").stat().st_size > 1000
