"""One tile of a spatially split simulation: its people for the whole shot, step by step.

``TileSimulator`` has no Ray in it (the Ray actor, ``actor.TileActor``, wraps one, and the
tests also run several in one process). Every step is one bulk-synchronous round:

1. ``step(t, incoming)`` takes the messages of the adjacent tiles, made from their state at
   frame t: people who moved into this tile (migrants, with all their fields, ``people``)
   and halo people (ghosts: q, qd, rod, heading) of the tiles' borders.
2. Owned and ghost people are merged in ascending global id and stepped by
   ``rollout_step`` (the one force assembly of the project); the owned rows are kept and
   recorded, the ghosts' new states are thrown away.
3. From the new states (frame t+1): whoever is now in another tile leaves for it with all
   fields; whoever is within ``HALO`` of an adjacent tile goes there as a ghost (and stays
   here as one if they just left but are still near). These are the messages of step t+1.

An owned person's step reads only people within the interaction radius, all of whom are
here as owned or ghost people at their frame-t state, and the neighbour sums run in global
id order, so each tile computes the same numbers as a single process would
(``tests/ray``). Shapes as in ``people``; units m, s, kg, N.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import LDPError
from ..physics.frames import rotate_xy
from ..physics.rollout import (
    COMPONENTS,
    PhysicsConfig,
    RolloutInput,
    check_finite,
    rollout_init,
    rollout_step,
)
from . import people as P
from .tiles import HALO, Tiling, tile_distance, tile_of


class TileSimulator:
    """The people of tile ``tile`` of ``tiling`` (see the module docstring).

    learned: the networks (``LearnedForces``) or None; config: ``PhysicsConfig``; steps:
    60 Hz steps of the shot. ``stats`` holds per step: seconds of compute (merging and
    ``rollout_step``), seconds of preparing the messages, bytes sent, owned and ghost
    counts."""

    def __init__(self, tile: int, tiling: Tiling, learned, config: PhysicsConfig, steps: int):
        self.tile = tile
        self.tiling = tiling
        self.learned = learned
        self.config = config
        self.steps = steps
        self.peers = tiling.adjacent(tile)
        self.with_hidden = learned is not None and config.learned_self_force
        self.owned: dict = {}
        self.near: dict = {}  # people who left this tile but are still within its halo
        self.mu = None
        self._records: list[tuple] = []
        self.stats = {k: [] for k in ("compute_s", "messages_s", "sent_bytes", "owned", "ghosts")}

    def start(self, ids, inp: RolloutInput) -> list[dict | None]:
        """Take the tile's people at frame 0 (ids (M,) global, ``inp`` their B = 1 rollout
        input) → the messages of frame 0, one per peer (``peers`` order; None = nothing)."""
        params, state = rollout_init(inp, self.learned, self.config, dense_pairs=False)
        self.mu = params.mu
        self.owned = P.from_rollout(ids, inp, params, state)
        return self._messages()

    def step(self, t: int, incoming: list[dict | None], last: bool = False) -> list[dict | None]:
        """Step t → t+1 with the peers' messages of frame t (see the module docstring) →
        the messages of frame t+1 (all None when ``last``)."""
        clock = time.perf_counter()
        messages = [m for m in incoming if m]
        migrants = [m["migrants"] for m in messages if m.get("migrants")]
        if migrants:
            self.owned = P.join([self.owned, *migrants])
        ghosts = P.join([m["ghosts"] for m in messages if m.get("ghosts")] + [self.near])
        if P.size(self.owned):
            params, state, push, rows = P.tile_inputs(
                self.owned, ghosts, t, self.mu, self.with_hidden
            )
            state, out = rollout_step(params, state, push, self.learned, self.config, True)
            self.owned = P.update_state(self.owned, state, rows)
            owned = self.owned
            check_finite(owned["q"], owned["qd"], owned["rod"], t, owned["id"])
            comps = np.stack([c[0][rows] for c in out.components], axis=1)
            self._records.append((t, self.owned["id"], self.owned["q"], self.owned["qd"],
                                  self.owned["rod"], out.force[0][rows], comps))  # fmt: skip
        compute = time.perf_counter() - clock
        clock = time.perf_counter()
        result = [None] * len(self.peers) if last else self._messages()
        self.stats["compute_s"].append(compute)
        self.stats["messages_s"].append(time.perf_counter() - clock)
        self.stats["sent_bytes"].append(
            sum(P.nbytes(m.get("migrants")) + P.nbytes(m.get("ghosts")) for m in result if m)
        )
        self.stats["owned"].append(P.size(self.owned))
        self.stats["ghosts"].append(P.size(ghosts))
        return result

    def _messages(self) -> list[dict | None]:
        """Split off the people who left, and pick the ghosts of each peer (frame t+1)."""
        owned = self.owned
        if not P.size(owned):
            self.near = {}
            return [None] * len(self.peers)
        # The same world positions as the neighbour search (rollout._interaction_sparse).
        world = rotate_xy(owned["q"], owned["heading"])[:, :2]
        dest = tile_of(self.tiling, world)
        close = tile_distance(self.tiling, world, [*self.peers, self.tile]) < HALO
        stray = (dest != self.tile) & ~np.isin(dest, self.peers)
        if stray.any():
            i = int(np.flatnonzero(stray)[0])
            raise LDPError(
                f"tile {self.tile}: person {int(owned['id'][i])} moved more than one tile in "
                f"one step (to {world[i].round(3).tolist()} m)"
            )
        messages: list[dict | None] = []
        for c, peer in enumerate(self.peers):
            moving = dest == peer
            ghost = close[:, c] & ~moving
            message = {}
            if moving.any():
                message["migrants"] = P.take(owned, moving)
            if ghost.any():
                message["ghosts"] = P.take(owned, ghost, P.GHOST_FIELDS)
            messages.append(message or None)
        leaving = dest != self.tile
        self.near = {}
        if leaving.any():  # (copying the table, push rows and all, only when someone left)
            self.near = P.take(owned, leaving & close[:, -1], P.GHOST_FIELDS)
            self.owned = P.take(owned, ~leaving)
        return messages

    def records(self) -> dict:
        """Everything the owned people did, one row per person and step: step (R,), id (R,),
        q, qd (R, 4) and rod (R,) at frame step+1, force (R, 4) net and components
        (R, 5, 4) of the step (``COMPONENTS`` order)."""
        if not self._records:
            empty = np.zeros((0, 4))
            return {"step": np.zeros(0, np.int64), "id": np.zeros(0, np.int64), "q": empty,
                    "qd": empty, "rod": np.zeros(0), "force": empty,
                    "components": np.zeros((0, len(COMPONENTS), 4))}  # fmt: skip
        cols = list(zip(*self._records, strict=True))
        steps = np.concatenate(
            [np.full(len(ids), t) for t, ids in zip(cols[0], cols[1], strict=True)]
        )
        names = ("id", "q", "qd", "rod", "force", "components")
        return {
            "step": steps,
            **{k: np.concatenate(v) for k, v in zip(names, cols[1:], strict=True)},
        }
