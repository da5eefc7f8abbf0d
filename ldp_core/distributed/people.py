"""A tile's people as per-person tables: the rollout's arrays cut and joined by person.

A table is a dict ``field → array`` whose first axis is the person (the batch axis B = 1 of
the rollout dropped); every field of one table has the same length M:

* ``id`` (M,) int64: the person's index in the scene (global id);
* state (``RolloutState``): ``q``, ``qd`` (M, 4), ``rod`` (M,) m, ``s_prev`` (M, 4); and,
  when the LSTM self-force runs (dataset protocol), ``h``, ``c`` (M, 2, H) float32, the
  live and the rest LSTM state of ``OnnxLearnedForces`` (whose rows are ordered (2, B, N));
* parameters (``RolloutParams``): ``rod0``, ``mass``, ``heading`` (M,), ``target`` (M, 4),
  and with networks ``rest_self`` (M, 7), ``rest_rod`` (M,);
* pushes per 60 Hz step: ``push`` (M, S, 4), ``replace`` (M, S), ``push_force`` (M, S, 3),
  ``push_distance`` (M, S).

Owned people carry all fields (a migrating person moves with all of them). Halo (ghost)
people carry ``GHOST_FIELDS`` only, the state that another person's pair terms read; their
own step runs on stand-in values and is thrown away (``tile_inputs``).
"""

from __future__ import annotations

import numpy as np

from ..physics.rollout import (
    RolloutInput,
    RolloutParams,
    RolloutState,
    StepInput,
    self_features,
)

#: What a neighbour's pair terms read of a person (``rollout._interaction_sparse``).
GHOST_FIELDS = ("id", "q", "qd", "rod", "heading")
_PUSH_FIELDS = ("push", "replace", "push_force", "push_distance")
_STAND_IN_MASS = 70.0  # kg: ghosts' own (discarded) step needs some mass


def from_rollout(ids, inp: RolloutInput, params: RolloutParams, state: RolloutState) -> dict:
    """The table of the people of a B = 1 rollout (``rollout_init`` of their input)."""
    table = {
        "id": np.asarray(ids, dtype=np.int64),
        "q": state.q[0],
        "qd": state.qd[0],
        "rod": state.rod[0],
        "s_prev": state.s_prev[0],
        "rod0": params.rod0[0],
        "mass": params.mass[0],
        "heading": params.heading[0],
        "target": params.target[0],
        "push": inp.push[0],
        "replace": inp.replace[0],
        "push_force": inp.push_force[0],
        "push_distance": inp.push_distance[0],
    }
    if params.rest_self is not None:  # the dataset LSTM's rest twin (not the artist stage's)
        table["rest_self"] = params.rest_self[0]
    if params.rest_rod is not None:
        table["rest_rod"] = params.rest_rod[0]
    if state.hidden is not None:
        table["h"], table["c"] = (_per_person(x, len(table["id"])) for x in state.hidden)
    return table


def _per_person(rows: np.ndarray, m: int) -> np.ndarray:
    """LSTM rows (k·M, H) in (k, 1, M) order → (M, k, H): k = 2 streams (the dataset LSTM
    and its rest twin) or 4 (the artist stage's, with their mirror images)."""
    return rows.reshape(rows.shape[0] // m, m, -1).transpose(1, 0, 2)


def _rows(per_person: np.ndarray) -> np.ndarray:
    """(M, 2, H) → LSTM rows (2·M, H), contiguous."""
    return np.ascontiguousarray(per_person.transpose(1, 0, 2).reshape(-1, per_person.shape[2]))


def take(table: dict, index, fields=None) -> dict:
    """The rows ``index`` of a table (all fields, or ``fields``)."""
    return {k: v[index] for k, v in table.items() if fields is None or k in fields}


def join(tables: list[dict]) -> dict:
    """Tables with the same fields, one after the other (an empty list → an empty dict)."""
    tables = [t for t in tables if t]
    if not tables:
        return {}
    return {k: np.concatenate([t[k] for t in tables]) for k in tables[0]}


def size(table: dict) -> int:
    return len(table["id"]) if table else 0


def nbytes(table: dict | None) -> int:
    """Bytes of a table's arrays (what an exchange moves, without framing)."""
    return sum(v.nbytes for v in table.values()) if table else 0


def tile_inputs(owned: dict, ghosts: dict, t: int, mu, with_hidden: bool):
    """The rollout arrays of a tile at step t: owned and ghost people merged in ascending
    global id (so neighbour sums run in the scene's order, as in one process).

    Returns (params, state, StepInput, owned_rows): owned_rows (M_owned,) are the rows of
    the owned people (in their table's order) in the merged arrays. Ghosts get no push, the
    LSTM's initial state, and stand-ins for their parameters: only their q, qd, rod and
    heading reach an owned person."""
    m_own, m_ghost = size(owned), size(ghosts)
    ids = np.concatenate([owned["id"], ghosts["id"]]) if m_ghost else owned["id"]
    order = np.argsort(ids, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)

    def merged(own, ghost):
        both = np.concatenate([own, ghost]) if m_ghost else own
        return both[order][None]

    g = ghosts if m_ghost else {k: owned[k][:0] for k in GHOST_FIELDS}
    gq, gqd = g["q"], g["qd"]
    stand_in = {
        "s_prev": np.stack([gqd[:, 0], gqd[:, 1], gq[:, 2], gq[:, 3]], axis=-1),
        "rod0": g["rod"],
        "mass": np.full(len(g["id"]), _STAND_IN_MASS),
        "target": np.stack([0 * gq[:, 0], 0 * gq[:, 0], gq[:, 2], gq[:, 3]], axis=-1),
        "rest_rod": np.zeros(len(g["id"])),
    }
    if "rest_self" in owned:
        stand_in["rest_self"] = self_features(gq, 0 * gq, stand_in["mass"])
    names = ["q", "qd", "rod", "s_prev", "rod0", "mass", "heading", "target"]
    names += [k for k in ("rest_self", "rest_rod") if k in owned]
    field = {k: merged(owned[k], g[k] if k in GHOST_FIELDS else stand_in[k]) for k in names}
    params = RolloutParams(
        field["rod0"], field["mass"], np.ones((1, ids.size)), field["heading"], None,
        field["target"], field.get("rest_self"), field.get("rest_rod"), mu, False,
    )  # fmt: skip
    hidden = None
    if with_hidden:
        zeros = np.zeros((m_ghost, *owned["h"].shape[1:]), dtype=owned["h"].dtype)
        hidden = tuple(_rows(merged(owned[k], zeros)[0]) for k in ("h", "c"))
    state = RolloutState(field["q"], field["qd"], field["rod"], field["s_prev"], hidden)

    def pushes(name):
        own = owned[name][:, t]
        return merged(own, np.zeros((m_ghost, *own.shape[1:])))

    step_in = StepInput(*(pushes(name) for name in _PUSH_FIELDS))
    return params, state, step_in, rank[:m_own]


def update_state(owned: dict, state: RolloutState, rows: np.ndarray) -> dict:
    """The owned table with its state replaced by the rows ``rows`` of a stepped tile."""
    new = dict(owned)
    for name in ("q", "qd", "rod", "s_prev"):
        new[name] = getattr(state, name)[0][rows]
    if state.hidden is not None:
        for name, value in zip(("h", "c"), state.hidden, strict=True):
            new[name] = _per_person(value, state.q.shape[1])[rows]
    return new
