"""Bitwise-deterministic element-wise transcendental functions for numpy arrays.

numpy's SIMD sin/cos/atan2/exp kernels give results that depend on where an element
lies in memory (vector body vs. scalar tail), so the same input can give different last
bits from one call to the next, and a 100-step pendulum rollout amplifies that into
visible differences. These wrappers evaluate every element with the ``math`` module,
the same way each time, so inference is deterministic (same input → same output).
The arrays here are small (people × frames), so the cost is negligible.
"""

from __future__ import annotations

import math

import numpy as np


def _exact(fn, nargs: int = 1):
    """Element-wise ``fn`` of the ``math`` module as a float64 array function."""
    ufunc = np.frompyfunc(fn, nargs, 1)

    def apply(*args):
        arrays = [np.asarray(a, dtype=np.float64) for a in args]
        out = ufunc(*arrays)
        return np.asarray(out, dtype=np.float64) if isinstance(out, np.ndarray) else np.float64(out)

    apply.__name__ = fn.__name__
    return apply


sin = _exact(math.sin)
cos = _exact(math.cos)
exp = _exact(math.exp)
arcsin = _exact(math.asin)
arctan2 = _exact(math.atan2, 2)
