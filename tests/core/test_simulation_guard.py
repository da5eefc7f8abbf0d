"""A rollout that leaves the finite numbers stops at that step with a SimulationError naming
the person, in one process and in the tiled engine; it used to go on into the pair terms
and fail there (``IndexError: index -9223372036854775808`` in the sign-table lookup)."""

from __future__ import annotations

import numpy as np
import pytest

import ldp_core.physics.rollout as rollout_module
from ldp_core.distributed.assemble import simulate_tiles
from ldp_core.errors import LDPError, SimulationError
from ldp_core.physics.rollout import check_finite
from ldp_core.predict import ScenePredictor, build_inputs
from ldp_core.scene import load_scene

SCENE = {
    "version": 1, "fps": 60, "frames": 60,
    "people": [{"name": "back", "mass_kg": 80, "pose": "default"},
               {"name": "front", "mass_kg": 70, "pose": "default", "position_m": [0.6, 0.0]}],
    "pushes": [{"person": "back", "start_frame": 5, "duration_frames": 5, "preset": "strong",
                "direction_deg": 0}],
}  # fmt: skip


@pytest.fixture(scope="module")
def predictor():
    return ScenePredictor()


@pytest.fixture
def blow_up(monkeypatch):
    """The dynamics step returns NaN for the second person row from step 20 on."""
    real = rollout_module.step
    calls = {"n": 0}

    def step(q, qd, *args, **kwargs):
        q_next, qd_next = real(q, qd, *args, **kwargs)
        calls["n"] += 1
        if calls["n"] >= 20:
            q_next = q_next.copy()
            q_next[..., 1, 0] = np.nan
        return q_next, qd_next

    monkeypatch.setattr(rollout_module, "step", step)


def test_check_finite_names_the_people_and_the_step():
    q, qd, rod = np.zeros((1, 3, 4)), np.zeros((1, 3, 4)), np.ones((1, 3))
    check_finite(q, qd, rod, 0, ["a", "b", "c"])  # finite: nothing
    rod[0, 2] = np.inf
    with pytest.raises(SimulationError, match=r"step 8 \(0\.133 s\) for person c:"):
        check_finite(q, qd, rod, 7, ["a", "b", "c"])
    assert issubclass(SimulationError, LDPError)


def test_a_non_finite_step_stops_the_prediction_with_the_persons_name(predictor, blow_up):
    with pytest.raises(SimulationError, match=r"step 20 .* person 'front'"):
        predictor.predict(load_scene(SCENE))


def test_several_scenes_name_the_scene(predictor, blow_up):
    with pytest.raises(SimulationError, match=r"person 'front' of scene 1:"):
        predictor.predict_many([load_scene(SCENE), load_scene(SCENE)])


def test_the_tiled_engine_stops_too(predictor, blow_up):
    scene = load_scene(SCENE)
    inp, *_ = build_inputs(scene, predictor.presets())
    config = predictor.physics("group", False, scene.friction)
    with pytest.raises(SimulationError, match="left the finite numbers"):
        simulate_tiles(inp, inp.push.shape[2], predictor.regime("group", False)[0], config, 2)
