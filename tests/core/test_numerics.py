"""Deterministic transcendental functions: same value whatever the memory layout."""

import math

import numpy as np

from ldp_core import numerics


def test_values_match_math_and_do_not_depend_on_layout():
    rng = np.random.default_rng(0)
    base = rng.normal(0, 1.5, 257)
    buffer = np.zeros(600)
    results = []
    for offset, step in ((0, 1), (1, 1), (3, 2), (5, 1)):
        view = buffer[offset : offset + step * base.size : step]
        view[...] = base
        results.append((numerics.sin(view), numerics.cos(view), numerics.arctan2(view, 1.3)))
    for got in results[1:]:
        for a, b in zip(results[0], got, strict=True):
            np.testing.assert_array_equal(a, b)
    assert results[0][0][17] == math.sin(base[17])
    assert results[0][2][3] == math.atan2(base[3], 1.3)
    assert numerics.exp(np.float64(0.5)) == math.exp(0.5)
    assert numerics.arcsin(np.zeros((2, 3))).shape == (2, 3)
