"""Sparse interactions (neighbour lists) against the dense N × N oracle, locality, and
determinism.

The dense path (``rollout(..., dense_pairs=True)``, the code the sparse path replaced) is
the oracle: on random small scenes the sparse rollout must agree within 1e-9 m (in
artist scenes, own frames and all artist switches) and exactly (dataset protocol). A
person's motion must not depend, bit for bit, on people outside their interaction chain.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ldp_core.physics import forces
from ldp_core.physics.neighbours import dense_neighbours, find_neighbours
from ldp_core.physics.rollout import RolloutInput, rollout
from ldp_core.predict import ARTIST_SWITCHES, ScenePredictor


@pytest.fixture(scope="module")
def predictor() -> ScenePredictor:
    return ScenePredictor()


def _lists_to_mask(lists, m: int) -> np.ndarray:
    mask = np.zeros((m, m), dtype=bool)
    mask[lists.pairs[:, 0], lists.pairs[:, 1]] = True
    return mask


@pytest.mark.parametrize("people", [2, 13, 47, 48, 60, 400])
def test_neighbour_lists_select_the_dense_pairs(people):
    rng = np.random.default_rng(people)
    xy = rng.uniform(0.0, 0.45 * np.sqrt(people), size=(people, 2))
    xy[: people // 4] = xy[: people // 4].round(1)  # people on cell borders
    lists = find_neighbours(xy)
    q = np.concatenate([xy, np.zeros((people, 2))], axis=1)
    np.testing.assert_array_equal(_lists_to_mask(lists, people), forces.neighbours(q))
    assert lists.pairs.shape[0] > 0
    # rows hold ascending j, padded with the person themselves
    for n in range(people):
        row = lists.index[n][lists.valid[n] > 0]
        assert np.all(np.diff(row) > 0)
        assert np.all(lists.index[n][lists.valid[n] == 0] == n)
    group = rng.integers(0, 3, size=people)
    group[0] = -1
    xy[1] = np.nan
    a, b = find_neighbours(xy, group), dense_neighbours(xy, group)
    np.testing.assert_array_equal(a.index, b.index)
    np.testing.assert_array_equal(a.valid, b.valid)
    assert not np.isin(a.pairs, [0, 1]).any()
    assert np.all(group[a.pairs[:, 0]] == group[a.pairs[:, 1]])


def test_neighbour_lists_hold_far_apart_people():
    rng = np.random.default_rng(3)
    xy = rng.uniform(0.0, 10.0, size=(300, 2))
    xy[:4] += 1e17  # more cells than one integer key can number
    xy[4] = xy[0] + [0.3, 0.2]
    a, b = find_neighbours(xy), dense_neighbours(xy)
    np.testing.assert_array_equal(a.pairs, b.pairs)
    assert [4, 0] in a.pairs.tolist()


def _random_scene(rng, people: int, steps: int, artist: bool) -> RolloutInput:
    """People in a jittered block 0.3–0.45 m apart, a few pushed, random leans."""
    cols = int(np.ceil(np.sqrt(people)))
    k = np.arange(people)
    q0 = np.zeros((1, people, 4))
    q0[0, :, 0] = (k % cols) * 0.38 + rng.uniform(-0.06, 0.06, people)
    q0[0, :, 1] = (k // cols) * 0.42 + rng.uniform(-0.06, 0.06, people)
    q0[0, :, 2] = 0.05 + rng.normal(0, 0.03, people)
    q0[0, :, 3] = rng.normal(0, 0.03, people)
    pushed = rng.choice(people, size=max(1, people // 4), replace=False)
    push = np.zeros((1, people, steps, 4))
    replace = np.zeros((1, people, steps))
    force = np.zeros((1, people, steps, 3))
    distance = np.zeros((1, people, steps))
    heading = None
    if artist:
        heading = rng.uniform(-0.6, 0.6, size=(1, people))
        force[0, pushed, 5:20] = rng.uniform(-1, 1, (pushed.size, 1, 3)) * [400.0, 400.0, 0.0]
        distance[0, pushed] = 0.35
    else:
        push[0, pushed, 5:20] = rng.normal(0, 1, (pushed.size, 1, 4)) * [300, 150, 200, 60]
        replace[0, pushed, 5:20] = 1.0
    return RolloutInput(
        q0=q0,
        qd0=np.zeros_like(q0),
        rod0=rng.uniform(0.9, 1.05, (1, people)),
        mass=rng.uniform(55.0, 95.0, (1, people)),
        push=push,
        replace=replace,
        present=np.ones((1, people)),
        push_force=force if artist else None,
        push_distance=distance if artist else None,
        heading=heading,
    )


def _setup(predictor, artist: bool):
    config = predictor.core.physics("group")
    if artist:
        config = dataclasses.replace(config, **ARTIST_SWITCHES)
    return predictor.core.forces["group"], config


@pytest.mark.parametrize("artist", [True, False], ids=["artist", "protocol"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sparse_rollout_matches_the_dense_oracle(predictor, artist, seed):
    rng = np.random.default_rng(seed)
    inp = _random_scene(rng, people=int(rng.integers(5, 20)), steps=90, artist=artist)
    learned, config = _setup(predictor, artist)
    sparse = rollout(inp, 90, learned, config, record_components=True)
    dense = rollout(inp, 90, learned, config, record_components=True, dense_pairs=True)
    # the interaction matters in these scenes, so the comparison can fail
    assert np.abs(dense.components["interaction"]).max() > 1.0
    if artist:
        assert np.abs(sparse.q - dense.q).max() <= 1e-9
        assert np.abs(sparse.rod - dense.rod).max() <= 1e-9
    else:  # the dataset protocol must stay exactly what docs/RESULTS.md was made with
        np.testing.assert_array_equal(sparse.q, dense.q)
        np.testing.assert_array_equal(sparse.rod, dense.rod)
        np.testing.assert_array_equal(sparse.force, dense.force)


def _padded(inp: RolloutInput, n: int) -> RolloutInput:
    """``inp`` with people added up to n: absent (``present`` 0), standing 100 m away."""
    extra = n - inp.q0.shape[1]
    q_pad = np.zeros((1, extra, 4))
    q_pad[..., 0] = 100.0 * (1 + np.arange(extra))

    def more(x, fill=0.0):
        return np.concatenate([x, np.full((1, extra, *x.shape[2:]), fill)], axis=1)

    return inp._replace(
        q0=np.concatenate([inp.q0, q_pad], axis=1),
        qd0=more(inp.qd0),
        rod0=more(inp.rod0, 1.0),
        mass=more(inp.mass, 70.0),
        push=more(inp.push),
        replace=more(inp.replace),
        present=more(inp.present),
    )


def _join(a: RolloutInput, b: RolloutInput, axis: int) -> RolloutInput:
    """Two inputs as one: scenes (axis 0) or people of one scene (axis 1)."""
    return RolloutInput(
        *[None if x is None else np.concatenate([x, y], axis) for x, y in zip(a, b, strict=True)]
    )


def test_sparse_rollout_keeps_batched_scenes_apart(predictor):
    """Two scenes in one batch (the second padded) give each scene's own rollout."""
    rng = np.random.default_rng(5)
    a, b = _random_scene(rng, 9, 60, False), _padded(_random_scene(rng, 6, 60, False), 9)
    b.q0[0, :6, 0] += 0.2  # the scenes overlap in space: only the batch keeps them apart
    both = _join(a, b, axis=0)
    learned, config = _setup(predictor, False)
    out = rollout(both, 60, learned, config)
    np.testing.assert_array_equal(out.q[0], rollout(a, 60, learned, config).q[0])
    np.testing.assert_array_equal(out.q[1], rollout(b, 60, learned, config, dense_pairs=True).q[0])


@pytest.mark.parametrize("artist", [True, False], ids=["artist", "protocol"])
def test_far_group_does_not_change_anyones_motion(predictor, artist):
    """People 20 m away, packed or spread, pushed or not, leave a group's motion unchanged
    bit for bit (they are outside every interaction chain)."""
    rng = np.random.default_rng(11)
    near = _random_scene(rng, 8, 80, artist)
    learned, config = _setup(predictor, artist)
    alone = rollout(near, 80, learned, config)
    for far_people, spacing, shift in ((30, 0.2, 20.0), (5, 0.45, 35.0)):
        far = _random_scene(rng, far_people, 80, artist)
        q0 = far.q0.copy()
        q0[..., 0] = q0[..., 0] * spacing / 0.38 + shift  # packed: longer neighbour lists
        # The protocol's push rows replace the person's own forces; at full random strength
        # a group packed 0.2 m apart leaves the finite numbers (SimulationError) with the
        # shipped sets of either recipe, so the far group is pushed at a third of it.
        far = far._replace(q0=q0, push=far.push if artist else far.push / 3)
        joined = _join(near, far, axis=1)
        out = rollout(joined, 80, learned, config)
        assert np.abs(out.q[0, 8:, -1, :2] - out.q[0, 8:, 0, :2]).max() > 1e-3  # far ones move
        np.testing.assert_array_equal(out.q[0, :8], alone.q[0])
        np.testing.assert_array_equal(out.rod[0, :8], alone.rod[0])


def test_rollout_is_deterministic_across_runs(predictor):
    rng = np.random.default_rng(4)
    inp = _random_scene(rng, 30, 60, True)
    learned, config = _setup(predictor, True)
    a, b = rollout(inp, 60, learned, config), rollout(inp, 60, learned, config)
    assert a.q.tobytes() == b.q.tobytes() and a.rod.tobytes() == b.rod.tobytes()
