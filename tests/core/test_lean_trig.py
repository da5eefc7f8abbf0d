"""Lean angles' sines and cosines computed once per step (``mapping.lean_trig``): every
function that takes them gives the same bits as when it computes them itself."""

import numpy as np

from ldp_core.physics import dynamics
from ldp_core.physics.forces import contact, push_to_generalized
from ldp_core.physics.frames import state_in_frame
from ldp_core.physics.mapping import direction, lean_trig, rod_direction
from ldp_core.physics.self_frame import balance_force, rod_kinematics, standing_rod


def _states(n=6, seed=0):
    rng = np.random.default_rng(seed)
    q = np.column_stack([rng.normal(size=(n, 2)), rng.normal(0.05, 0.2, size=(n, 2))])
    return q, rng.normal(scale=0.5, size=(n, 4)), rng.uniform(0.9, 1.05, n), rng


def _same(a, b):
    for x, y in zip(a, b, strict=True):
        assert np.asarray(x).tobytes() == np.asarray(y).tobytes()


def test_functions_given_lean_trig_match_their_own():
    q, qd, rod, rng = _states()
    trig = lean_trig(q)
    assert direction(trig).tobytes() == rod_direction(q[:, 2], q[:, 3]).tobytes()
    mass, force = rng.uniform(60, 90, 6), rng.normal(size=(6, 4))
    _same(dynamics.step(q, qd, rod, mass, force, trig=trig), dynamics.step(q, qd, rod, mass, force))
    push = rng.normal(size=(6, 3))
    _same([push_to_generalized(push, rod, q, trig)], [push_to_generalized(push, rod, q)])
    _same(rod_kinematics(q, qd, rod, trig), rod_kinematics(q, qd, rod))
    _same([standing_rod(q, rod, trig)], [standing_rod(q, rod)])
    out, frame = rng.normal(size=(6, 6)), rng.normal(size=(6, 2))
    _same(balance_force(out, frame, q, rod, trig), balance_force(out, frame, q, rod))
    psi, to = rng.normal(size=6), rng.normal(size=6)
    _same(state_in_frame(q, qd, psi, to, trig), state_in_frame(q, qd, psi, to))
    # and the trig given is the one used
    other = lean_trig(q + 0.1)
    assert not np.array_equal(dynamics.step(q, qd, rod, mass, force, trig=other)[1],
                              dynamics.step(q, qd, rod, mass, force)[1])  # fmt: skip
    assert not np.array_equal(rod_kinematics(q, qd, rod, other)[0], rod_kinematics(q, qd, rod)[0])


def test_contact_given_lean_trig_matches_its_own():
    q, qd, rod, rng = _states(seed=1)
    q[:, :2] *= 0.15  # close enough to touch
    idx = np.array([[j for j in range(6) if j != n] for n in range(6)])
    q_n, qd_n, rod_n = q[:, None], qd[:, None], rod[:, None]
    mask, gate = np.ones(idx.shape), rng.uniform(0.2, 1.0, idx.shape)
    trig_n = lean_trig(q_n)
    given = contact(q_n, qd_n, rod_n, q[idx], qd[idx], rod[idx], mask, gate, trig_n=trig_n)
    own = contact(q_n, qd_n, rod_n, q[idx], qd[idx], rod[idx], mask, gate)
    assert np.abs(own).max() > 1.0  # they do touch
    assert given.tobytes() == own.tobytes()
