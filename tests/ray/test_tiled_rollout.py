"""Tiles stepped in one process (``assemble.simulate_tiles``, no Ray) against the rollout of
one process: the same states and forces, with people crossing tile borders and pushes
travelling across them; with the LSTM and the interaction MLP (dataset protocol) too."""

from __future__ import annotations

import numpy as np
import pytest
from ray_support import crowd, tile_history

from ldp_core.distributed.assemble import gather, initial_world_xy, simulate_tiles, split_inputs
from ldp_core.distributed.tiles import plan_tiles
from ldp_core.errors import LDPError
from ldp_core.predict import ScenePredictor, build_inputs
from ldp_core.scene import load_scene


@pytest.fixture(scope="module")
def predictor():
    return ScenePredictor()


def _run_both(predictor, scene, tiles):
    reference, heading, _, protocol = predictor.simulate(scene)
    inp, *_ = build_inputs(scene, predictor.presets())
    config = predictor.physics("group", protocol, None if protocol else scene.friction)
    learned = predictor.regime("group", protocol)[0]
    tiled, tiling, stats = simulate_tiles(inp, inp.push.shape[2], learned, config, tiles)
    return reference, tiled, tiling, stats, heading


def assert_same_rollout(reference, tiled) -> None:
    """States and net forces bit for bit; the components by value (a person with nobody
    near in a tile gets 0·q as interaction force, whose zeros may carry a sign)."""
    for name in ("q", "qd", "rod", "force"):
        a, b = getattr(reference, name), getattr(tiled, name)
        assert a.shape == b.shape and a.tobytes() == b.tobytes(), name
    assert list(reference.components) == list(tiled.components)
    for name, value in reference.components.items():
        np.testing.assert_array_equal(value, tiled.components[name])


@pytest.mark.parametrize("tiles", [2, 4])
def test_tiles_equal_one_process(predictor, tiles):
    scene = load_scene(crowd(frames=120))
    reference, tiled, tiling, stats, heading = _run_both(predictor, scene, tiles)
    assert tiling.count == tiles
    assert_same_rollout(reference, tiled)
    history = tile_history(reference.q[0], heading, tiling)
    pushed = {scene.names.index(p.person) for p in scene.pushes}
    assert (history != history[:, :1]).any(axis=1).sum() >= 1, "nobody crossed a border"
    travel = np.abs(reference.q[0, :, -1, 0] - reference.q[0, :, 0, 0])
    pushed_tiles = {history[p, 0] for p in pushed}
    far_side = [i for i in range(len(scene.names)) if history[i, 0] not in pushed_tiles]
    assert travel[far_side].max() > 0.05, "the push did not reach across the border"
    assert all(max(s["ghosts"]) > 0 for s in stats)


def test_dataset_protocol_tiles_carry_the_lstm_state(predictor):
    scene = load_scene(crowd(frames=60, protocol=True))
    reference, tiled, tiling, stats, heading = _run_both(predictor, scene, 2)
    assert_same_rollout(reference, tiled)
    history = tile_history(reference.q[0], heading, tiling)
    assert (history != history[:, :1]).any(axis=1).sum() >= 5  # migrants with their LSTM


def test_gather_refuses_a_lost_person_step():
    inp, *_ = build_inputs(load_scene(crowd(frames=20)))
    parts = split_inputs(inp, plan_tiles(initial_world_xy(inp), 2))
    assert sorted(np.concatenate([ids for ids, _ in parts]).tolist()) == list(range(288))
    n = inp.q0.shape[1]
    records = {"step": np.repeat(np.arange(4), n), "id": np.tile(np.arange(n), 4),
               "q": np.zeros((4 * n, 4)), "qd": np.zeros((4 * n, 4)), "rod": np.ones(4 * n),
               "force": np.zeros((4 * n, 4)), "components": np.zeros((4 * n, 5, 4))}  # fmt: skip
    with pytest.raises(LDPError, match="person 0 has 0 records at step 4"):
        gather([records], inp, 5)
    records["id"][1] = 0
    with pytest.raises(LDPError, match="person 0 has 2 records at step 0"):
        gather([records], inp, 4)


def test_a_restore_batch_tells_how_far_it_is(predictor, monkeypatch):
    """``TileActor.restore`` reports its batch's body stage to a ``RestoreProgress`` (which
    the Ray engine's driver reads, so a long restoration is not silent): the same bodies as
    ``restore_people`` alone, fractions that only grow, and 1.0 at the end."""
    from types import SimpleNamespace

    from ldp_core.distributed import actor as actor_module

    scene = load_scene(crowd(frames=30))
    pred = predictor.predict(scene)
    out, _, height, protocol = predictor.simulate(scene)
    args = (scene, out.q[0], out.qd[0], out.rod[0], pred.q, height, protocol)
    ticks = iter(range(10**6))  # each clock reading 1 s later: no report is held back
    monkeypatch.setattr(actor_module.time, "monotonic", lambda: float(next(ticks)))
    calls = []
    handle = SimpleNamespace(set=SimpleNamespace(remote=lambda job, f: calls.append((job, f))))
    tile = actor_module.TileActor.__new__(actor_module.TileActor)
    tile.predictor = predictor
    motions = tile.restore(*args, handle, 1)
    for motion, name in zip(motions, scene.names, strict=True):
        assert motion.rotations.tobytes() == pred.motions[name].rotations.tobytes()
    fractions = [f for _, f in calls]
    assert {job for job, _ in calls} == {1} and len(fractions) > 5
    assert fractions == sorted(fractions) and fractions[-1] == 1.0


def test_restore_progress_sums_the_batches_and_never_goes_back():
    from ldp_core.distributed.actor import RestoreProgress

    board = RestoreProgress(3)
    board.set(0, 0.5)
    board.set(2, 1.5)  # clamped
    board.set(0, 0.25)  # a late, older report
    assert board.total() == 1.5 and board.done == [0.5, 0.0, 1.0]
