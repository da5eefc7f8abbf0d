"""Neighbour lists without an N² pass: who is within the interaction radius of whom.

``find_neighbours(xy, group, radius)`` returns, for M people, every ordered pair (n, j)
with ``j ≠ n``, the same ``group`` (scene) and cart distance ``|r_n − r_j| < radius``,
where the distance is computed exactly as the dense mask ``forces.neighbours`` computes it
(``sqrt(Δx² + Δy²)``), so both select the same pairs bit for bit.

Layout (``Neighbours``): padded neighbour lists, one row per person, the neighbours of a
row in ascending j — the order in which the dense sum over j meets them — padded with the
person themselves (a finite, masked-out pair). Sums over the K axis then add the same
terms in the same order as the dense sums over N, with exact zeros in between, and a
person's sums do not depend on K (on how crowded someone elsewhere is).

Search: a uniform cell grid with cells one radius wide; each person is compared with the
people of the 3×3 cells around their own, found by binary search in the people sorted by
cell. Cost O(M log M) for the sort plus O(candidates); at 1000 people in a crowd the
grid is ~0.5 ms per step where the dense pass is tens of ms (``scripts/bench/bench.py
--neighbours`` measures it against a dense pass and, when scipy is installed, its k-d
tree). Small groups (``DENSE_BELOW`` people) take the direct pass, which is cheaper there
and selects the same pairs.

Units: m. Shapes: xy (M, 2); group (M,) int; index, valid (M, K).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Below this many people the direct all-pairs pass is cheaper than building the grid.
DENSE_BELOW = 48


class Neighbours(NamedTuple):
    """Padded neighbour lists of M people.

    index: (M, K) int64, the neighbours j of person n in ascending order, padded with n;
    valid: (M, K) float64, 1.0 for a real neighbour, 0.0 for padding;
    pairs: (P, 2) int64 rows (n, j) of the real pairs in row-major order of ``index``
    (sorted by n, then j); slot: (P,) int64, the column of each pair in its row.
    """

    index: np.ndarray
    valid: np.ndarray
    pairs: np.ndarray
    slot: np.ndarray

    @property
    def width(self) -> int:
        """K, the longest neighbour list (0 if nobody has a neighbour)."""
        return self.index.shape[1]


def _distance(xy: np.ndarray, n: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Cart distances of the pairs (n, j), computed like ``forces.neighbours`` does."""
    r = xy[n] - xy[j]
    return np.sqrt(r[:, 0] * r[:, 0] + r[:, 1] * r[:, 1])


def _dense_candidates(xy: np.ndarray, group: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    m = xy.shape[0]
    n, j = np.nonzero((group[:, None] == group[None, :]) & ~np.eye(m, dtype=bool))
    return n, j


def _grid_candidates(
    xy: np.ndarray, group: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (n, j), j ≠ n, of people in the same or adjacent cells of the same group."""
    # Cells a hair wider than the radius: a pair closer than the radius then never lies
    # two cells apart, whatever the rounding of the division.
    cell = np.floor(xy / (radius * (1.0 + 1e-9)))
    cell -= cell.min(axis=0)
    g = np.unique(group, return_inverse=True)[1]
    # A margin of one empty cell on each side, so that a neighbouring cell's key never
    # aliases a cell of the next column or group.
    nx, ny = cell[:, 0].max() + 3.0, cell[:, 1].max() + 3.0
    if nx * ny * (g.max() + 1.0) > 2.0**62:
        cell = np.stack([_compress(cell[:, 0]), _compress(cell[:, 1])], axis=1)
        nx, ny = cell[:, 0].max() + 3.0, cell[:, 1].max() + 3.0
    cx = cell[:, 0].astype(np.int64) + 1
    cy = cell[:, 1].astype(np.int64) + 1
    nx, ny = int(nx), int(ny)
    key = (g * nx + cx) * ny + cy
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    # The three cells (cx + dx, cy − 1 … cy + 1) are consecutive keys: one range per dx.
    column = key[:, None] + (np.arange(-1, 2) * ny)[None, :]
    lo = np.searchsorted(sorted_key, column - 1, side="left").ravel()
    hi = np.searchsorted(sorted_key, column + 1, side="right").ravel()
    count = hi - lo
    total = int(count.sum())
    # Expand the ranges [lo, hi) into one position per candidate.
    start = np.cumsum(count) - count
    pos = np.arange(total) - np.repeat(start - lo, count)
    n = np.repeat(np.arange(xy.shape[0]).repeat(3), count)
    j = order[pos]
    keep = n != j
    return n[keep], j[keep]


def _compress(values: np.ndarray) -> np.ndarray:
    """Cell coordinates renumbered 0, 1, … keeping which cells touch (those 1 apart stay 1
    apart, others become 2 apart): the grid's key then fits however far people stand."""
    unique, inverse = np.unique(values, return_inverse=True)
    step = np.where(np.diff(unique) == 1.0, 1.0, 2.0)
    return np.concatenate([[0.0], np.cumsum(step)])[inverse]


def find_neighbours(xy, group=None, radius: float = 0.5) -> Neighbours:
    """Neighbour lists of M people (see the module docstring).

    xy: (M, 2) cart positions in one common frame (m); group: (M,) int, people of
    different groups never pair (None: one group); people with a negative group or a
    non-finite position get no neighbours. radius: m, pairs strictly closer count.
    """
    xy = np.asarray(xy, dtype=np.float64)
    m = xy.shape[0]
    group = np.zeros(m, dtype=np.int64) if group is None else np.asarray(group, np.int64)
    take = np.flatnonzero((group >= 0) & np.all(np.isfinite(xy), axis=1))
    sub_xy, sub_group = xy[take], group[take]
    if take.size < DENSE_BELOW:
        n, j = _dense_candidates(sub_xy, sub_group)
    else:
        n, j = _grid_candidates(sub_xy, sub_group, radius)
    close = _distance(sub_xy, n, j) < radius
    n, j = take[n[close]], take[j[close]]
    pair_key = np.sort(n * m + j)
    return _pad(m, pair_key // m, pair_key % m)


def _pad(m: int, n: np.ndarray, j: np.ndarray) -> Neighbours:
    """Padded lists from pairs sorted by (n, j)."""
    counts = np.bincount(n, minlength=m)
    width = int(counts.max()) if m else 0
    row_start = np.cumsum(counts) - counts
    slot = np.arange(n.size) - row_start[n]
    index = np.repeat(np.arange(m, dtype=np.int64)[:, None], width, axis=1)
    valid = np.zeros((m, width))
    index[n, slot] = j
    valid[n, slot] = 1.0
    return Neighbours(index, valid, np.stack([n, j], axis=1).astype(np.int64), slot)


def dense_neighbours(xy, group=None, radius: float = 0.5) -> Neighbours:
    """The same lists by the direct all-pairs pass (reference for tests and benchmarks)."""
    xy = np.asarray(xy, dtype=np.float64)
    m = xy.shape[0]
    group = np.zeros(m, dtype=np.int64) if group is None else np.asarray(group, np.int64)
    ok = (group >= 0) & np.all(np.isfinite(xy), axis=1)
    n, j = _dense_candidates(xy, np.where(ok, group, -1 - np.arange(m)))
    keep = ok[n] & ok[j]
    n, j = n[keep], j[keep]
    close = _distance(xy, n, j) < radius
    return _pad(m, n[close], j[close])
