"""The tile grid: balanced owners, rectangles that agree with the owners, halos that hold
every neighbour within the interaction radius, and a clear error for too many tiles."""

from __future__ import annotations

import numpy as np
import pytest

from ldp_core.distributed.tiles import HALO, MIN_TILE_M, plan_tiles, tile_distance, tile_of
from ldp_core.errors import LDPError
from ldp_core.physics import constants as K
from ldp_core.physics.neighbours import find_neighbours


def _crowd(n: int, width: float, depth: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform([0.0, 0.0], [width, depth], size=(n, 2))


@pytest.mark.parametrize(("tiles", "grid"), [(1, (1, 1)), (2, (2, 1)), (3, (3, 1)), (4, (4, 1)),
                                             (6, (3, 2))])  # fmt: skip
def test_grid_cuts_the_short_way_and_balances_people(tiles, grid):
    xy = _crowd(2000, 30.0, 12.0)
    tiling = plan_tiles(xy, tiles)
    assert (tiling.kx, tiling.ky) == grid
    counts = np.bincount(tile_of(tiling, xy), minlength=tiles)
    assert counts.sum() == 2000
    # quantile edges: within a few % of equal shares (x and y quantiles are cut separately)
    assert counts.max() - counts.min() < 0.1 * 2000 / tiles + 20


def test_owner_is_the_tile_whose_rectangle_holds_the_person():
    xy = _crowd(500, 10.0, 10.0, seed=1)
    tiling = plan_tiles(xy, 4)
    owner = tile_of(tiling, xy)
    dist = tile_distance(tiling, xy, list(range(tiling.count)))
    assert np.all(dist[np.arange(500), owner] == 0.0)
    for tile in range(tiling.count):
        x_lo, x_hi, y_lo, y_hi = tiling.bounds(tile)
        mine = xy[owner == tile]
        assert np.all((mine[:, 0] >= x_lo) & (mine[:, 0] < x_hi))
        assert np.all((mine[:, 1] >= y_lo) & (mine[:, 1] < y_hi))
    # outside the crowd people still have an owner (the outer tiles reach to infinity)
    far = np.array([[-100.0, -100.0], [100.0, 100.0]])
    assert tile_of(tiling, far).tolist() == [0, tiling.count - 1]


def test_every_neighbour_of_an_owned_person_is_in_the_halo():
    # a dense crowd with many pairs across the borders, some exactly on an edge
    xy = _crowd(3000, 12.0, 12.0, seed=2)
    tiling = plan_tiles(xy, 4)
    xy[:50, 0] = tiling.x_edges[0]
    owner = tile_of(tiling, xy)
    lists = find_neighbours(xy, None, K.NEIGHBOUR_RADIUS)
    n, j = lists.pairs[:, 0], lists.pairs[:, 1]
    across = owner[n] != owner[j]
    assert across.sum() > 500
    dist = tile_distance(tiling, xy, list(range(tiling.count)))
    # j is a ghost of n's tile
    assert np.all(dist[j[across], owner[n[across]]] < HALO)
    # and that tile is j's tile or one next to it
    for a, b in zip(owner[n[across]], owner[j[across]], strict=True):
        assert b in tiling.adjacent(int(a))


def test_adjacent_tiles_of_a_grid():
    tiling = plan_tiles(_crowd(4000, 20.0, 20.0, seed=3), 9)
    assert (tiling.kx, tiling.ky) == (3, 3)
    assert tiling.adjacent(4) == [0, 1, 2, 3, 5, 6, 7, 8]
    assert tiling.adjacent(0) == [1, 3, 4]
    assert tiling.adjacent(8) == [4, 5, 7]


def test_too_many_tiles_for_the_crowd_is_a_clear_error():
    xy = _crowd(40, 3.0, 0.5)
    with pytest.raises(LDPError, match=r"--tiles 4: 4 tiles along x would be narrower than"):
        plan_tiles(xy, 4)
    assert MIN_TILE_M == pytest.approx(2 * HALO)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(LDPError, match="--tiles must be an integer >= 1"):
            plan_tiles(xy, bad)
