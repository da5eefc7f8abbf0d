"""The physics' array namespace: numpy's stack replaced by a filled array, the same result."""

import numpy as np
import pytest

from ldp_core.physics.backend import namespace


def test_stack_is_numpys_stack_on_every_axis():
    xp = namespace(np.zeros(1))
    rng = np.random.default_rng(0)
    parts = [rng.normal(size=(3, 2)) for _ in range(4)]
    for axis in (0, 1, 2, -1, -2, -3):
        ours, theirs = xp.stack(parts, axis=axis), np.stack(parts, axis=axis)
        assert ours.shape == theirs.shape and ours.dtype == theirs.dtype
        assert ours.tobytes() == theirs.tobytes()  # same values, C order
    mixed = xp.stack([np.array([True, False]), np.array([0.5, 2.0])], axis=-1)
    assert mixed.dtype == np.float64 and mixed.tolist() == [[1.0, 0.5], [0.0, 2.0]]
    assert xp.stack([1.0, np.float64(2.0)]).tolist() == [1.0, 2.0]


def test_stack_refuses_what_numpy_refuses():
    xp = namespace(np.zeros(1))
    with pytest.raises(ValueError, match="one shape"):
        xp.stack([np.zeros(3), np.zeros(4)])
    with pytest.raises(ValueError, match="out of bounds"):
        xp.stack([np.zeros(3), np.zeros(3)], axis=2)
