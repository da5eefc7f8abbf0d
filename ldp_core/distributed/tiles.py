"""Spatial tiles of the floor: which tile owns a person, and which tiles see them as a halo.

The floor is cut by a rectilinear grid of kx × ky tiles (``plan_tiles``): inner edges at
quantiles of the people's initial positions, so each tile starts with about the same number
of people; the outer tiles reach to infinity, so everybody is always in exactly one tile.
A person is **owned** by the tile that contains their cart position (``tile_of``; a tile is
``[x_lo, x_hi) × [y_lo, y_hi)``) and is a **halo** (ghost) person of every other tile whose
rectangle lies closer than ``HALO`` (``tile_distance``).

Why a halo of the interaction radius R is enough when states are exchanged every step: a
pair interacts when the cart distance ``√(Δx² + Δy²) < R``; if n lies in tile j, the
distance of j's neighbour m to the rectangle of j is at most each coordinate difference
(clamped), so it is at most their distance, and the rounded values keep that order (the
subtractions, squares and the square root are monotonic). ``HALO`` adds 1 cm on top.

Tiles are at least ``MIN_TILE_M`` wide, twice the halo, so a person within the halo of a
tile is in a tile next to it (the grid's 3 × 3 neighbourhood), and a step (a few cm at
60 Hz) never carries anyone past the next tile. Units: m, world axes (x, y).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..errors import LDPError
from ..physics import constants as K

#: Halo width (m): the interaction radius plus 1 cm of margin.
HALO = K.NEIGHBOUR_RADIUS + 0.01
#: The narrowest inner tile (m): two halos.
MIN_TILE_M = 2 * HALO


class Tiling(NamedTuple):
    """A kx × ky grid: x_edges (kx − 1,), y_edges (ky − 1,) inner edges in m (ascending).
    Tile index ``iy * kx + ix``."""

    x_edges: np.ndarray
    y_edges: np.ndarray

    @property
    def kx(self) -> int:
        return len(self.x_edges) + 1

    @property
    def ky(self) -> int:
        return len(self.y_edges) + 1

    @property
    def count(self) -> int:
        return self.kx * self.ky

    def bounds(self, tile: int) -> tuple[float, float, float, float]:
        """(x_lo, x_hi, y_lo, y_hi) of a tile; ±inf at the outside."""
        ix, iy = tile % self.kx, tile // self.kx
        xe = np.concatenate([[-math.inf], self.x_edges, [math.inf]])
        ye = np.concatenate([[-math.inf], self.y_edges, [math.inf]])
        return float(xe[ix]), float(xe[ix + 1]), float(ye[iy]), float(ye[iy + 1])

    def adjacent(self, tile: int) -> list[int]:
        """The other tiles of the 3 × 3 neighbourhood of ``tile``, ascending."""
        ix, iy = tile % self.kx, tile // self.kx
        return [
            jy * self.kx + jx
            for jy in range(max(iy - 1, 0), min(iy + 2, self.ky))
            for jx in range(max(ix - 1, 0), min(ix + 2, self.kx))
            if (jx, jy) != (ix, iy)
        ]


def _grid_shape(k: int, width: float, depth: float) -> tuple[int, int]:
    """kx × ky = k with the shortest total border length ((kx − 1)·depth + (ky − 1)·width)."""
    best = None
    for kx in range(1, k + 1):
        if k % kx:
            continue
        ky = k // kx
        cost = (kx - 1) * depth + (ky - 1) * width
        if best is None or cost < best[0]:
            best = (cost, kx, ky)
    return best[1], best[2]


def _edges(values: np.ndarray, parts: int, axis: str, tiles: int) -> np.ndarray:
    """Inner edges at the quantiles of values; the inner tiles must be ``MIN_TILE_M`` wide
    (the outer ones reach to infinity)."""
    edges = np.quantile(values, np.arange(1, parts) / parts) if parts > 1 else np.zeros(0)
    if parts > 2 and np.diff(edges).min() < MIN_TILE_M:
        raise LDPError(
            f"--tiles {tiles}: {parts} tiles along {axis} would be narrower than "
            f"{MIN_TILE_M:.2f} m (the crowd spans {values.max() - values.min():.2f} m); "
            "use fewer tiles"
        )
    return edges


def plan_tiles(xy: np.ndarray, tiles: int) -> Tiling:
    """A grid of ``tiles`` tiles for people at xy (M, 2) m (see the module docstring).

    Raises ``LDPError`` when ``tiles`` is not ≥ 1 or the crowd is too small to cut into tiles
    at least ``MIN_TILE_M`` wide."""
    if isinstance(tiles, bool) or not isinstance(tiles, int) or tiles < 1:
        raise LDPError(f"--tiles must be an integer >= 1, got {tiles!r}")
    xy = np.asarray(xy, dtype=np.float64)
    if tiles == 1:
        return Tiling(np.zeros(0), np.zeros(0))
    span = xy.max(axis=0) - xy.min(axis=0)
    kx, ky = _grid_shape(tiles, float(span[0]), float(span[1]))
    return Tiling(_edges(xy[:, 0], kx, "x", tiles), _edges(xy[:, 1], ky, "y", tiles))


def tile_of(tiling: Tiling, xy: np.ndarray) -> np.ndarray:
    """The owning tile (M,) int64 of people at xy (M, 2) m."""
    ix = np.searchsorted(tiling.x_edges, xy[:, 0], side="right")
    iy = np.searchsorted(tiling.y_edges, xy[:, 1], side="right")
    return (iy * tiling.kx + ix).astype(np.int64)


def tile_distance(tiling: Tiling, xy: np.ndarray, tiles: list[int]) -> np.ndarray:
    """Distance (M, len(tiles)) m of each person at xy (M, 2) to each tile's rectangle (0
    inside), as ``√(dx² + dy²)`` of the clamped coordinate differences."""
    out = np.empty((xy.shape[0], len(tiles)))
    for c, tile in enumerate(tiles):
        x_lo, x_hi, y_lo, y_hi = tiling.bounds(tile)
        dx = np.maximum(np.maximum(x_lo - xy[:, 0], xy[:, 0] - x_hi), 0.0)
        dy = np.maximum(np.maximum(y_lo - xy[:, 1], xy[:, 1] - y_hi), 0.0)
        out[:, c] = np.sqrt(dx * dx + dy * dy)
    return out
