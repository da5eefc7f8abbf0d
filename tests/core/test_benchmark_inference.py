"""scripts/bench/benchmark_inference.py: the synthetic line scene it times (no timing here)."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ldp_core.errors import SceneError
from ldp_core.kinematics import motion_positions
from ldp_core.physics.inputs import batch_trials
from ldp_core.skeleton import ANKLES

from ._synthetic import load_script, synthetic_trial

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "bench" / "benchmark_inference.py"


@pytest.fixture(scope="module")
def bench():
    return load_script("bench/benchmark_inference")


def _feet(positions):
    return 0.5 * (positions[:, 0, ANKLES[0]] + positions[:, 0, ANKLES[1]])


def test_line_scene_places_repeated_people_on_a_line(bench):
    rng = np.random.default_rng(5)
    source = synthetic_trial(rng, people=3, frames=6)
    source = dataclasses.replace(source, masses=np.array([60.0, 70.0, 80.0]))
    line = bench.line_scene(source, people=7, spacing=0.35)
    assert line.num_people == 7 and line.num_frames == source.num_frames
    feet = _feet(line.positions)
    start = _feet(source.positions)[0]
    np.testing.assert_allclose(feet[:, 0], start[0] + 0.35 * np.arange(7), atol=1e-12)
    np.testing.assert_allclose(feet[:, 1], start[1], atol=1e-12)
    np.testing.assert_allclose(feet[:, 2], _feet(source.positions)[[0, 1, 2, 0, 1, 2, 0], 2])
    np.testing.assert_array_equal(line.masses, [60, 70, 80, 60, 70, 80, 60])
    np.testing.assert_array_equal(line.push, source.push)
    for k, motion in enumerate(line.motions):  # the motions and the positions agree (FK)
        np.testing.assert_allclose(motion_positions(motion), line.positions[k], atol=1e-9)
        moved = line.positions[k] - source.positions[k % 3]
        np.testing.assert_allclose(moved, np.broadcast_to(moved[0, 0], moved.shape), atol=1e-12)
    assert np.all(batch_trials([line]).inputs.present == 1)


def test_line_scene_rejects_bad_sizes(bench):
    source = synthetic_trial(np.random.default_rng(6))
    with pytest.raises(SceneError, match="people >= 1 and spacing > 0 m"):
        bench.line_scene(source, people=0, spacing=0.35)
    with pytest.raises(SceneError, match="spacing > 0 m, got 3, -0.1"):
        bench.line_scene(source, people=3, spacing=-0.1)
