"""The Ray engine: one scene split into spatial tiles, one actor per tile, the same result.

``predict_ray(scene, model_dir=None, tiles=None, address=None, cpus=None, ...) ->
Prediction`` is ``ScenePredictor.predict`` on a Ray cluster (``ldp predict --engine ray``):

1. The driver builds the rollout input (``predict.build_inputs``), cuts the floor into
   ``tiles`` tiles (``tiles.plan_tiles``; default: one per CPU of the cluster) and starts
   one ``TileActor`` per tile, each with its own onnxruntime sessions and its people.
2. Steps run bulk-synchronously, in time order, for the whole shot: each actor's step t
   takes the messages its adjacent tiles made at frame t (migrants, halo people) and
   returns its messages of frame t+1. The driver only passes object references along
   (Ray moves the data between the actors), keeping ``WINDOW`` steps in flight.
3. The driver gathers every person's pendulum trajectory (it needs them for
   ``forces.npz`` and ``summary.json`` anyway) and has the actors restore the bodies in
   contiguous batches of people — restoration is per person and needs no neighbours, so
   equal batches balance the work whatever the crowd did, and run on the sessions the
   actors already hold. The actors tell a small ``RestoreProgress`` actor how far each
   batch is, which the driver reports every ``POLL_S`` (a long restoration is not silent).
4. The result is a ``Prediction`` like ``ScenePredictor.predict``'s; ``predict_io.write_outputs``
   writes it. Nothing is written before everything has succeeded.

A failing actor (an exception, a crash, a node lost) ends the run with one ``LDPError``
naming the tile and the cause; the actors are killed and a local cluster is shut down.
"""

from __future__ import annotations

import dataclasses
import os
import secrets
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import LDPError
from ..predict import (
    Cancelled,
    Prediction,
    ScenePredictor,
    build_inputs,
    default_model_dir,
    model_presets,
)
from ..runtime.clearance import clearance_units
from ..runtime.model_set import read_model_set
from .actor import RestoreProgress, TileActor, num_returns
from .assemble import forces_dict, gather, initial_world_xy, route, split_inputs, world_states
from .cluster import ray_session
from .tiles import plan_tiles

#: Steps submitted ahead of the slowest finished one: enough to hide the driver's round
#: trips, few enough that a failure is seen soon.
WINDOW = 4
#: Actor names: ``ldp-<run>-tile-<k>`` (``ray list actors`` shows them).
ACTOR_PREFIX = "ldp-"
#: Progress units of one restore batch, and how often (s) the driver reports the batches'.
RESTORE_UNITS = 100
POLL_S = 0.5


@dataclasses.dataclass
class RayRun:
    """What a run measured: per-tile stats (``TileSimulator.stats``), wall seconds of the
    stages (start, simulate, gather, restore), and the tiling."""

    tiles: int
    grid: tuple[int, int]
    stats: list
    seconds: dict


def predict_ray(
    scene,
    model_dir=None,
    tiles: int | None = None,
    address: str | None = None,
    cpus: int | None = None,
    foot_contact: bool = True,
    progress: Callable[[int, int], object] | None = None,
    run_info: list | None = None,
) -> Prediction:
    """Predict ``scene`` on Ray (module docstring) → ``Prediction``, the same as
    ``ScenePredictor(model_dir).predict(scene)``.

    tiles: number of tiles (default: the cluster's CPUs, at most one per 10 people);
    address: join this cluster, else start a local one on 127.0.0.1 with ``cpus`` CPUs;
    progress(done, total) as in ``ScenePredictor.predict``; run_info: a list that receives the
    run's ``RayRun``. Raises ``LDPError`` for a failing actor, bad tiles, a cluster that
    cannot be joined."""
    return _with_actors(scene, model_dir, tiles, address, cpus, foot_contact, progress,
                        run_info, restore=True)  # fmt: skip


def simulate_ray(scene, model_dir=None, tiles=None, address=None, cpus=None, progress=None,
                 run_info=None):  # fmt: skip
    """The IPM rollout alone on Ray, like ``ScenePredictor.simulate`` → (RolloutOutput local to
    each person's frame, heading (N,), cart height (N,), protocol flag); arguments as in
    ``predict_ray``."""
    return _with_actors(scene, model_dir, tiles, address, cpus, True, progress, run_info,
                        restore=False)  # fmt: skip


def _with_actors(scene, model_dir, tiles, address, cpus, foot_contact, progress, run_info,
                 restore):  # fmt: skip
    model_dir = Path(model_dir).resolve() if model_dir is not None else default_model_dir()
    # Failed results are reported here, once; Ray would log each unread one again.
    os.environ.setdefault("RAY_IGNORE_UNHANDLED_ERRORS", "1")
    with ray_session(address, cpus) as ray:
        actors = []
        try:
            return _run(ray, scene, str(model_dir), tiles, foot_contact, progress, actors,
                        run_info, restore)  # fmt: skip
        except _TileFailure as failure:
            raise LDPError(f"ray engine: {_describe(*failure.args, actors)}") from None
        except ray.exceptions.RayError as exc:
            raise LDPError(f"ray engine: {_describe(exc, None, actors)}") from None
        finally:
            for actor in actors:
                ray.kill(actor)


def _run(ray, scene, model_dir, tiles, foot_contact, progress, actors, run_info, restore):
    clock = time.perf_counter()
    seconds = {}
    presets = model_presets(read_model_set(model_dir or default_model_dir()))
    inp, heading, height, protocol = build_inputs(scene, presets)
    steps = inp.push.shape[2]
    n = len(scene.people)
    cluster_cpus = float(ray.cluster_resources().get("CPU", 1.0))
    if tiles is None:
        tiles = max(1, min(int(cluster_cpus), n // 10))
    tiling = plan_tiles(initial_world_xy(inp), tiles)
    k = tiling.count
    chunks = k if restore else 0
    clearing = clearance_units(n) if restore and not protocol else 0
    report = _reporter(progress, steps + chunks * RESTORE_UNITS + clearing)
    report(0)
    scenario = "single" if n == 1 else "group"
    remote = ray.remote(num_cpus=min(1.0, cluster_cpus / k), max_restarts=0)(TileActor)
    run = secrets.token_hex(4)
    friction = None if protocol else scene.friction
    for tile in range(k):
        named = remote.options(name=f"{ACTOR_PREFIX}{run}-tile-{tile}")
        args = (tile, tiling, model_dir, foot_contact, scenario, protocol, friction, steps)
        actors.append(named.remote(*args))
    ids = _get(ray, [a.load.remote() for a in actors])
    if len(set(ids)) != 1:
        raise LDPError(f"ray engine: the actors loaded different model sets: {sorted(set(ids))}")
    seconds["start"] = time.perf_counter() - clock
    clock = time.perf_counter()
    _steps(ray, actors, tiling, split_inputs(inp, tiling), steps, report)
    seconds["simulate"] = time.perf_counter() - clock
    clock = time.perf_counter()
    stats = _get(ray, [a.stats.remote() for a in actors])
    out = gather(_get(ray, [a.records.remote() for a in actors]), inp, steps)
    seconds["gather"] = time.perf_counter() - clock
    info = RayRun(k, (tiling.kx, tiling.ky), stats, seconds)
    if run_info is not None:
        run_info.append(info)
    if not restore:
        return out, heading, height, protocol
    clock = time.perf_counter()
    q_world, qd_world = world_states(out, heading)
    bounds = np.linspace(0, n, chunks + 1).astype(int)
    counter = ray.remote(num_cpus=0)(RestoreProgress).remote(chunks)
    actors.append(counter)  # killed with the tiles
    jobs = []
    for c in range(chunks):
        a, b = int(bounds[c]), int(bounds[c + 1])
        part = dataclasses.replace(scene, people=scene.people[a:b], pushes=())
        jobs.append(actors[c % k].restore.remote(part, out.q[0, a:b], out.qd[0, a:b],
                                                 out.rod[0, a:b], q_world[a:b], height[a:b],
                                                 protocol, counter, c))  # fmt: skip
    pending = list(jobs)
    while pending:
        _, pending = ray.wait(pending, num_returns=len(pending), timeout=POLL_S)
        done = ray.get(counter.total.remote()) if pending else chunks
        report(steps + int(RESTORE_UNITS * done))
    motions = []
    for c, job in enumerate(jobs):
        motions += _get(ray, [job], [c % k])[0]
    start = steps + chunks * RESTORE_UNITS
    motions = ScenePredictor.clear_bodies(motions, q_world, out.rod[0], protocol,
                                          lambda done, _total: report(start + done))  # fmt: skip
    report(start + clearing)
    seconds["restore"] = time.perf_counter() - clock
    sampled = dict(zip(scene.names, motions, strict=True))
    forces = forces_dict(out)
    return Prediction(scene, sampled, heading, q_world, qd_world, out.rod[0], height, forces,
                      protocol, ids[0])  # fmt: skip


def _steps(ray, actors, tiling, parts, steps: int, report) -> None:
    """Frame 0 and every step on the actors, bulk-synchronously: step t of a tile gets the
    references of its peers' messages of frame t; ``WINDOW`` steps stay in flight."""
    peers = [tiling.adjacent(tile) for tile in range(len(actors))]
    outgoing = [
        _refs(a.start.options(num_returns=num_returns(peers[i])).remote(*parts[i]))
        for i, a in enumerate(actors)
    ]
    in_flight = []
    for t in range(steps):
        incoming = [
            route(outgoing, peers, tile) if peers[tile] else [] for tile in range(len(actors))
        ]
        outgoing = [
            _refs(a.step.options(num_returns=num_returns(peers[i])).remote(
                t, t == steps - 1, *incoming[i]))
            for i, a in enumerate(actors)
        ]  # fmt: skip
        in_flight.append(outgoing)
        if len(in_flight) > WINDOW:
            _wait(ray, [ref for refs in in_flight.pop(0) for ref in refs])
            report(t - WINDOW + 1)
    for refs in in_flight:
        _get(ray, refs)
    report(steps)


def _refs(value) -> list:
    return list(value) if isinstance(value, (list, tuple)) else [value]


def _wait(ray, refs: list) -> None:
    """Until ``refs`` are done, without fetching them (a failed one counts as done: every
    later step depends on it and fails too, and the final ``ray.get`` raises the error)."""
    ready, _ = ray.wait(refs, num_returns=len(refs), fetch_local=False)
    del ready


def _reporter(progress, total: int):
    def report(done: int) -> None:
        if progress is not None and progress(done, total) is False:
            raise Cancelled("prediction cancelled")

    return report


class _TileFailure(Exception):
    """(Ray error, tile) of a result that could not be had."""


def _get(ray, refs: list, tiles: list[int] | None = None) -> list:
    """``ray.get`` of each tile's reference (``refs[i]`` from tile ``tiles[i]``, default i),
    one after the other, so that a failure names the tile it came from."""
    results = []
    for i, ref in enumerate(refs):
        try:
            results.append(ray.get(ref))
        except ray.exceptions.RayError as exc:
            raise _TileFailure(exc, i if tiles is None else tiles[i]) from None
    return results


def _describe(exc, tile, actors) -> str:
    """One line for a Ray error: the tile whose actor failed (the one that died, if an actor
    died, else the one whose result failed), and the root cause."""
    cause = exc
    while getattr(cause, "cause", None) is not None and cause.cause is not cause:
        cause = cause.cause
    names = {actor._actor_id.hex(): i for i, actor in enumerate(actors)}
    for err in (cause, exc):
        if getattr(err, "actor_id", None) in names:
            tile = names[err.actor_id]
            break
    where = "an actor" if tile is None else f"tile {tile}"
    if isinstance(cause, LDPError):
        return f"{where}: {cause}"
    lines = [line.strip() for line in str(cause).splitlines() if line.strip()]
    return f"{where} failed: {type(cause).__name__}: {lines[0] if lines else ''}"
