"""Cutting a scene's rollout input into tiles, and putting the tiles' records back together.

``split_inputs`` gives each tile its people at frame 0 (global ids ascending);
``gather`` scatters the tiles' per-step records into the arrays one process would have
produced (``RolloutOutput``, B = 1) and checks that every person has exactly one row per
step; ``world_states`` and ``forces_dict`` turn them into the world-axis states and force
components of a ``Prediction`` the same way ``ScenePredictor.predict`` does. ``simulate_tiles``
runs all tiles in this process (no Ray: the reference the tests hold the Ray engine to, and
a way to see the tiling's own cost). Shapes: N people, S steps; as in ``physics.rollout``.
"""

from __future__ import annotations

import numpy as np

from ..errors import LDPError
from ..physics.frames import rotate_xy, state_in_frame
from ..physics.rollout import COMPONENTS, RolloutInput, RolloutOutput
from .tile import TileSimulator
from .tiles import Tiling, plan_tiles, tile_of

_PER_PERSON = ("q0", "qd0", "rod0", "mass", "push", "replace", "present", "push_force",
               "push_distance", "heading")  # fmt: skip


def initial_world_xy(inp: RolloutInput) -> np.ndarray:
    """Cart positions (N, 2) m at frame 0 in world axes (as the neighbour search sees them)."""
    return rotate_xy(inp.q0[0], inp.heading[0])[:, :2]


def split_inputs(inp: RolloutInput, tiling: Tiling) -> list[tuple[np.ndarray, RolloutInput]]:
    """(ids, B = 1 rollout input of those people) per tile, owners taken at frame 0."""
    if inp.group is not None:
        raise LDPError("the tiled engine simulates one scene at a time (group must be None)")
    owner = tile_of(tiling, initial_world_xy(inp))
    parts = []
    for tile in range(tiling.count):
        ids = np.flatnonzero(owner == tile)
        fields = {name: getattr(inp, name)[:, ids] for name in _PER_PERSON}
        parts.append((ids, RolloutInput(**fields)))
    return parts


def gather(records: list[dict], inp: RolloutInput, steps: int) -> RolloutOutput:
    """The tiles' records (``TileSimulator.records``) as one rollout's output (B = 1).

    Raises ``LDPError`` when a person-step is missing or doubled (a tile lost someone)."""
    n = inp.q0.shape[1]
    q = np.empty((n, steps + 1, 4))
    qd = np.empty((n, steps + 1, 4))
    rod = np.empty((n, steps + 1))
    force = np.empty((n, steps, 4))
    parts = np.empty((len(COMPONENTS), n, steps, 4))
    q[:, 0], qd[:, 0], rod[:, 0] = inp.q0[0], inp.qd0[0], inp.rod0[0]
    count = np.zeros((n, steps), dtype=np.int64)
    for rec in records:
        who, t = rec["id"], rec["step"]
        q[who, t + 1], qd[who, t + 1], rod[who, t + 1] = rec["q"], rec["qd"], rec["rod"]
        force[who, t] = rec["force"]
        parts[:, who, t] = rec["components"].transpose(1, 0, 2)
        np.add.at(count, (who, t), 1)
    if (count != 1).any():
        person, step = (int(i) for i in np.argwhere(count != 1)[0])
        raise LDPError(
            f"tiled simulation: person {person} has {count[person, step]} records at step "
            f"{step} (expected exactly 1)"
        )
    components = dict(zip(COMPONENTS, (p[None] for p in parts), strict=True))
    return RolloutOutput(q[None], qd[None], rod[None], force[None] if steps else None,
                         components if steps else None)  # fmt: skip


def world_states(out: RolloutOutput, heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q, qd (N, S+1, 4) of a B = 1 output in world axes (as ``ScenePredictor.predict``)."""
    q_local, qd_local = out.q[0], out.qd[0]
    psi = heading[:, None]
    return state_in_frame(q_local, qd_local, psi + 0 * q_local[..., 0], 0 * psi)


def forces_dict(out: RolloutOutput) -> dict:
    """component → (N, S, 4) and ``net``, in the order of ``ScenePredictor.predict``."""
    n = out.q.shape[1]
    forces = {k: v[0] for k, v in (out.components or {}).items()}
    forces["net"] = out.force[0] if out.force is not None else np.zeros((n, 0, 4))
    for name in COMPONENTS:
        forces.setdefault(name, np.zeros((n, 0, 4)))
    return forces


def route(outgoing: list[list], peers: list[list[int]], tile: int) -> list:
    """The messages that tile ``tile`` receives: from each of its peers, the one that peer
    addressed to it (``outgoing[i]`` is in the order of ``peers[i]``)."""
    return [outgoing[i][peers[i].index(tile)] for i in peers[tile]]


def simulate_tiles(inp: RolloutInput, steps: int, learned, config, tiles: int):
    """All tiles in this process, in lockstep → (RolloutOutput, tiling, per-tile stats)."""
    tiling = plan_tiles(initial_world_xy(inp), tiles)
    sims = [TileSimulator(k, tiling, learned, config, steps) for k in range(tiling.count)]
    parts = split_inputs(inp, tiling)
    outgoing = [sim.start(ids, part) for sim, (ids, part) in zip(sims, parts, strict=True)]
    peers = [sim.peers for sim in sims]
    for t in range(steps):
        incoming = [route(outgoing, peers, k) for k in range(len(sims))]
        outgoing = [
            sim.step(t, inc, t == steps - 1) for sim, inc in zip(sims, incoming, strict=True)
        ]
    out = gather([sim.records() for sim in sims], inp, steps)
    return out, tiling, [sim.stats for sim in sims]
