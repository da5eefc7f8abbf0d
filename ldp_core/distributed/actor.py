"""The Ray actor of one tile: its own onnxruntime sessions and a ``TileSimulator``.

``TileActor`` is a plain class; the engine makes it a Ray actor (``ray.remote``) at run
time, so importing this module needs no Ray. Each actor loads the model set itself
(``ScenePredictor``: the networks, single-threaded, as in one process), so a cluster node needs
the same model folder (the path the driver names; the engine checks that every actor
loaded the same model id) and ``ldp_core`` installed. Methods return plain arrays, dicts and
``Motion`` objects, which Ray moves between processes.
"""

from __future__ import annotations

import time

from ..physics.rollout import RolloutInput
from ..predict import ScenePredictor
from .tile import TileSimulator
from .tiles import Tiling


class TileActor:
    """Tile ``tile`` of ``tiling`` for a shot of ``steps`` 60 Hz steps (``TileSimulator``),
    with the physics of ``ScenePredictor.physics(scenario, protocol, friction)``. ``load`` reads
    the models (a task of its own, so that a failure there reaches the driver as the
    original exception rather than as a dead actor)."""

    def __init__(self, tile: int, tiling: Tiling, model_dir: str, foot_contact: bool,
                 scenario: str, protocol: bool, friction, steps: int):  # fmt: skip
        self.args = (tile, tiling, model_dir, foot_contact, scenario, protocol, friction, steps)
        self.predictor = None
        self.sim = None

    def load(self) -> str:
        """Load and check the model set → its id (``ScenePredictor.model_id``)."""
        tile, tiling, model_dir, foot_contact, scenario, protocol, friction, steps = self.args
        self.predictor = ScenePredictor(model_dir, foot_contact=foot_contact)
        config = self.predictor.physics(scenario, protocol, friction)
        learned = self.predictor.regime(scenario, protocol)[0]
        self.sim = TileSimulator(tile, tiling, learned, config, steps)
        return self.predictor.model_id

    def start(self, ids, inp: RolloutInput):
        """Frame 0 (``TileSimulator.start``); one return value per peer (at least one)."""
        return _returns(self.sim.start(ids, inp))

    def step(self, t: int, last: bool, *incoming):
        """Step t (``TileSimulator.step``) with the peers' messages as separate arguments
        (Ray resolves object references only at the top level of the arguments)."""
        return _returns(self.sim.step(t, list(incoming), last))

    def records(self) -> dict:
        return self.sim.records()

    def stats(self) -> dict:
        return self.sim.stats

    def restore(self, scene, q_local, qd_local, rod, q_world, cart_height, protocol,
                progress=None, job: int = 0):  # fmt: skip
        """Bodies of a batch of people (``ScenePredictor.restore_people``); ``progress``: a
        ``RestoreProgress`` actor told this job's fraction done, at most every 0.2 s."""
        report = None
        if progress is not None:
            last = [0.0]

            def report(fraction: float) -> None:
                now = time.monotonic()
                if now - last[0] >= 0.2:
                    last[0] = now
                    progress.set.remote(job, fraction)

        motions = self.predictor.restore_people(
            scene, q_local, qd_local, rod, q_world, cart_height, protocol, report
        )
        if progress is not None:
            progress.set.remote(job, 1.0)
        return motions


class RestoreProgress:
    """What each restore job has done (a fraction of its people's body stage): the actors
    tell it as they go, the driver reads the sum (made a Ray actor at run time)."""

    def __init__(self, jobs: int):
        self.done = [0.0] * jobs

    def set(self, job: int, fraction: float) -> None:
        self.done[job] = max(self.done[job], min(float(fraction), 1.0))

    def total(self) -> float:
        return sum(self.done)


def _returns(messages: list):
    """Messages as an actor method's return values: a list for several, the one value for
    one (``num_returns=1``), a placeholder None for none (a tile without peers)."""
    if len(messages) > 1:
        return messages
    return messages[0] if messages else None


def num_returns(sim_peers: list[int]) -> int:
    """The ``num_returns`` of ``start`` and ``step`` for a tile with these peers."""
    return max(1, len(sim_peers))
