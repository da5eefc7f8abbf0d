"""The Ray engine on this machine: per-tile step time, halo traffic, speed-up, cost model.

    .venv/bin/python scripts/bench/bench_ray.py --people 10000 --frames 120 \
        --json docs/scaling.json --docs
    .venv/bin/python scripts/bench/bench_ray.py --smoke          # 300 people, 20 frames, no files
    .venv/bin/python scripts/bench/bench_ray.py --address HEAD:6379 --people 100000 \
        --tiles 64                                           # a cluster
    .venv/bin/python scripts/bench/bench_ray.py --report docs/scaling.json --docs  # a past run

One process: the crowd of ``ldp_core.crowd.crowd_scene`` (rows 0.4 m × 0.55 m, one person
in 40 pushed), a local Ray cluster on 127.0.0.1 with ``--cpus`` CPUs (its start-up timed), then,
``--repeats`` times each and in this order: the IPM rollout in this process
(``ScenePredictor.simulate``), on Ray with 1 and with ``--tiles`` tiles (``simulate_ray``), and
with ``--whole`` the whole prediction locally and on Ray (``ScenePredictor.predict``,
``predict_ray``). Per Ray run: each tile's median step compute (merge + ``rollout_step``),
message preparation, people owned and ghosts, bytes sent per step; the driver's wall time
per step and what it adds to the slowest tile (the per-step latency). A micro-benchmark
gives Ray's round trip (one empty actor call) and the driver's cost to submit one task.
Whether the Ray results are bitwise the local ones is checked on every run. With
``--docs`` the measured tables and the projection of the cost model (``cost_model``) are
written into docs/SCALING.md between its ``bench_ray`` markers. The machine is shared:
quote medians and the load average printed with them.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from ldp_core.crowd import crowd_scene
from ldp_core.distributed.tiles import HALO
from ldp_core.provenance import git_state, machine_line, script_command

ROOT = Path(__file__).resolve().parents[2]

DOC = ROOT / "docs" / "SCALING.md"
BEGIN, END = "<!-- bench_ray:begin -->", "<!-- bench_ray:end -->"
GHOST_BYTES = 88  # id, q, qd, rod, heading: 11 × 8 bytes (people.GHOST_FIELDS)
MACHINES = (1, 8, 64, 512)
CORES = 2  # per machine in the projection: machines like this one, one actor per core
CROWDS = (10_000, 100_000, 1_000_000)
DENSITY = 1 / (0.4 * 0.55)  # people per m² of the benchmark crowd


def _median(values) -> float:
    return float(statistics.median(values)) if len(values) else 0.0


def _tile_table(stats: list[dict]) -> list[dict]:
    rows = []
    for k, s in enumerate(stats):
        rows.append({
            "tile": k, "compute_ms": 1e3 * _median(s["compute_s"]),
            "messages_ms": 1e3 * _median(s["messages_s"]), "owned": _median(s["owned"]),
            "ghosts": _median(s["ghosts"]), "sent_bytes": _median(s["sent_bytes"]),
            "max_sent_bytes": float(max(s["sent_bytes"], default=0)),
        })  # fmt: skip
    return rows


def _same(a, b) -> bool:
    pairs = ((a.q, b.q), (a.qd, b.qd), (a.rod, b.rod), (a.force, b.force))
    return all(np.asarray(x).tobytes() == np.asarray(y).tobytes() for x, y in pairs)


def _ray_overheads(ray, calls: int = 200) -> dict:
    """Median ms of one empty actor round trip, and of submitting one task (no wait)."""

    @ray.remote(num_cpus=0)
    class Echo:
        def ping(self, x=None):
            return x

    echo = Echo.remote()
    ray.get(echo.ping.remote())
    trips = []
    for _ in range(calls):
        start = time.perf_counter()
        ray.get(echo.ping.remote())
        trips.append(time.perf_counter() - start)
    start = time.perf_counter()
    refs = [echo.ping.remote() for _ in range(calls)]
    submit = (time.perf_counter() - start) / calls
    ray.get(refs)
    ray.kill(echo)
    return {"round_trip_ms": 1e3 * _median(trips), "submit_ms": 1e3 * submit}


def _halves(scene: dict) -> list[dict]:
    """The crowd cut at the median x into two scenes (as two tiles would cut it)."""
    x = np.array([p["position_m"][0] for p in scene["people"]])
    cut = np.median(x)
    parts = []
    for side in (x < cut, x >= cut):
        people = [p for p, keep in zip(scene["people"], side, strict=True) if keep]
        names = {p["name"] for p in people}
        pushes = [q for q in scene["pushes"] if q["person"] in names]
        parts.append({**scene, "people": people, "pushes": pushes})
    return parts


def _half_worker(job) -> float:
    """Rollout seconds of one scene in this (fresh) process, started at ``start_at``."""
    models, scene, start_at = job
    from ldp_core.predict import ScenePredictor
    from ldp_core.scene import load_scene

    predictor = ScenePredictor(models)
    predictor.simulate(load_scene(crowd_scene(50, 5)))
    loaded = load_scene(scene)
    time.sleep(max(0.0, start_at - time.time()))
    start = time.perf_counter()
    predictor.simulate(loaded)
    return time.perf_counter() - start


def two_processes(args) -> dict:
    """What this machine gives two CPU-bound processes now: each half of the crowd's rollout
    alone, then both at once in two processes (no Ray) → the ideal speed-up of 2 tiles."""
    import multiprocessing

    halves = _halves(crowd_scene(args.people, args.frames))
    context = multiprocessing.get_context("spawn")
    with context.Pool(2) as pool:
        alone = [pool.apply(_half_worker, ((args.models, h, 0.0),)) for h in halves]
        start_at = time.time() + 10.0  # both loaded and warm by then
        both = pool.map(_half_worker, [(args.models, h, start_at) for h in halves])
    return {"alone_s": alone, "together_s": both, "ideal_speed_up": sum(alone) / max(both)}


def compute_scan(predictor, args, sizes=(300, 1000, 3000)) -> list[dict]:
    """A tile's median step compute (merge + ``rollout_step``) against its people, one tile
    in this process (no Ray, no second process competing): the points t0 and c are fitted
    to, with the run of the whole crowd."""
    from ldp_core.distributed.assemble import simulate_tiles
    from ldp_core.predict import build_inputs
    from ldp_core.scene import load_scene

    points = []
    for n in (*sizes, args.people):
        inp, *_ = build_inputs(load_scene(crowd_scene(n, 31)))
        config = predictor.physics("group", False, None)
        _, _, stats = simulate_tiles(inp, 30, predictor.core.forces["group"], config, 1)
        points.append({"people": n, "compute_ms": 1e3 * _median(stats[0]["compute_s"])})
    return points


def measure(args) -> dict:
    from ldp_core.distributed.cluster import ray_session
    from ldp_core.distributed.engine import predict_ray, simulate_ray
    from ldp_core.predict import ScenePredictor
    from ldp_core.scene import load_scene

    scene = load_scene(crowd_scene(args.people, args.frames))
    predictor = ScenePredictor(args.models)
    predictor.simulate(load_scene(crowd_scene(50, 5)))  # onnxruntime's first calls
    result = {"people": args.people, "frames": args.frames, "cpus": args.cpus,
              "tiles": args.tiles, "repeats": args.repeats}  # fmt: skip
    local = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        reference, *_ = predictor.simulate(scene)
        local.append(time.perf_counter() - start)
    steps = reference.q.shape[2] - 1
    result["steps"] = steps
    result["local_simulate_s"] = local
    result["compute_scan"] = compute_scan(predictor, args)
    if args.address is None:
        result["two_processes"] = two_processes(args)
    start = time.perf_counter()
    with ray_session(args.address, None if args.address else args.cpus) as ray:
        result["cluster_start_s"] = time.perf_counter() - start
        result["cpus"] = ray.cluster_resources().get("CPU")
        result["ray_overheads"] = _ray_overheads(ray)
        for tiles in (1, args.tiles):
            runs = []
            for _ in range(args.repeats):
                info = []
                start = time.perf_counter()
                out, *_ = simulate_ray(scene, args.models, tiles=tiles, run_info=info)
                wall = time.perf_counter() - start
                run = info[0]
                slowest = np.max([s["compute_s"] for s in run.stats], axis=0)
                runs.append({
                    "wall_s": wall, "stages_s": run.seconds, "grid": run.grid,
                    "tiles": _tile_table(run.stats), "identical": _same(reference, out),
                    "step_ms": 1e3 * run.seconds["simulate"] / steps,
                    "slowest_tile_ms": 1e3 * _median(slowest),
                })  # fmt: skip
                del out
            result[f"ray_simulate_{tiles}"] = runs
        if args.whole:
            del reference
            start = time.perf_counter()
            whole = predictor.predict(scene)
            result["local_predict_s"] = time.perf_counter() - start
            digest = _motion_bytes(whole)
            del whole
            info = []
            start = time.perf_counter()
            got = predict_ray(scene, args.models, tiles=args.tiles, run_info=info)
            result["ray_predict_s"] = time.perf_counter() - start
            result["ray_predict_stages_s"] = info[0].seconds
            result["ray_predict_identical"] = _motion_bytes(got) == digest
    return result


def _motion_bytes(prediction) -> str:
    import hashlib

    h = hashlib.sha256()
    for arr in (prediction.q, prediction.qd, prediction.rod, prediction.forces["net"]):
        h.update(np.ascontiguousarray(arr).tobytes())
    for name in prediction.names:
        m = prediction.motions[name]
        h.update(m.rotations.tobytes() + m.root_positions.tobytes())
    return h.hexdigest()


def cost_model(result: dict) -> dict:
    """The per-step cost model's parameters from the measurements, and its projection
    (docs/SCALING.md explains each term): a tile's step costs ``t0 + c·M`` for M people
    (owned and ghosts),
    plus the per-step latency L (driver wall per step − slowest tile), and the driver needs
    ``s`` per task it submits (one per tile and step). t0 and c are fitted (least squares of
    the relative error, t0 ≥ 0) to the compute scan: one tile in one process, so that a
    second process competing for the machine does not enter them."""
    m = np.array([p["people"] for p in result["compute_scan"]], dtype=float)
    t = np.array([p["compute_ms"] * 1e-3 for p in result["compute_scan"]])
    c_p, t0 = np.polyfit(m, t, 1, w=1.0 / t)  # relative residuals: small tiles count too
    if t0 < 0:  # the fixed part cannot be negative: a line through the origin then
        c_p, t0 = float(np.sum(m * t / t) / np.sum(m * m / t)), 0.0
    tiled = result[f"ray_simulate_{result['tiles']}"]
    latency = _median([r["step_ms"] - r["slowest_tile_ms"] for r in tiled]) * 1e-3
    over = result["ray_overheads"]
    params = {"compute_per_person_step_us": c_p * 1e6, "compute_fixed_ms": t0 * 1e3,
              "step_latency_ms": latency * 1e3, "submit_ms": over["submit_ms"],
              "round_trip_ms": over["round_trip_ms"], "halo_m": HALO,
              "ghost_bytes": GHOST_BYTES, "density_per_m2": DENSITY}  # fmt: skip
    rows = []
    for n in CROWDS:
        for machines in MACHINES:
            k = machines * CORES
            side = (n / DENSITY / k) ** 0.5  # m, a square tile
            ghosts = DENSITY * (4 * side * HALO + np.pi * HALO * HALO)  # interior tile
            owned = n / k
            compute = t0 + c_p * (owned + ghosts)
            border = DENSITY * side * HALO * GHOST_BYTES  # bytes per border side and step
            driver = k * over["submit_ms"] * 1e-3
            step = max(compute, driver) + latency
            speed_up = (t0 + c_p * n) / step
            rows.append({"people": n, "machines": machines, "tiles": k, "tile_m": side,
                         "owned": owned, "ghosts": ghosts, "compute_ms": compute * 1e3,
                         "border_kib": border / 1024, "driver_ms": driver * 1e3,
                         "step_ms": step * 1e3, "speed_up": speed_up})  # fmt: skip
    return {"params": params, "rows": rows}


def markdown(result: dict, model: dict) -> str:
    t, lines = result["tiles"], []
    load = result.get("load_average", {})
    lines += [
        f"* command: `{result['command']}`",
        f"* date: {result['date']}, git commit {result['commit']}",
        f"* machine: {result['machine']}; load average before / after: "
        f"{load.get('before')} / {load.get('after')} (a shared machine: other jobs ran)",
        f"* scene: `ldp_core.crowd.crowd_scene({result['people']}, {result['frames']})`, "
        f"{result['steps']} steps at 60 Hz; local Ray cluster with {result['cpus']} CPUs, "
        f"started in {result['cluster_start_s']:.1f} s; medians over {result['repeats']} "
        "run(s) and, inside a run, over the steps",
        "",
        "| run | wall s | per step ms | slowest tile ms | latency ms | bitwise = local |",
        "|---|---|---|---|---|---|",
    ]
    local = _median(result["local_simulate_s"])
    lines.append(f"| one process (`ScenePredictor.simulate`) | {local:.2f} | "
                 f"{1e3 * local / result['steps']:.1f} | — | — | — |")  # fmt: skip
    for tiles in (1, t):
        runs = result[f"ray_simulate_{tiles}"]
        lines.append(
            f"| Ray, {tiles} tile(s) (`simulate_ray`) | {_median([r['wall_s'] for r in runs]):.2f}"
            f" | {_median([r['step_ms'] for r in runs]):.1f} | "
            f"{_median([r['slowest_tile_ms'] for r in runs]):.1f} | "
            f"{_median([r['step_ms'] - r['slowest_tile_ms'] for r in runs]):.1f} | "
            f"{'yes' if all(r['identical'] for r in runs) else 'NO'} |"
        )
    two = result.get("two_processes")
    if two is not None:
        lines += [
            "",
            "Control without Ray: the rollout of each half of the crowd took "
            f"{two['alone_s'][0]:.2f} s and {two['alone_s'][1]:.2f} s alone, "
            f"{max(two['together_s']):.2f} s for both at once in two processes: this "
            f"machine offered two CPU-bound processes a speed-up of "
            f"{two['ideal_speed_up']:.2f}× during the run (2.0× on two free cores).",
        ]
    best = _median([r["wall_s"] for r in result[f"ray_simulate_{t}"]])
    steps_only = _median([r["stages_s"]["simulate"] for r in result[f"ray_simulate_{t}"]])
    lines += ["", f"Speed-up of the rollout with {t} actors on {result['cpus']} cores: "
              f"**{local / best:.2f}×** (wall, actor start and gather included); "
              f"{local / steps_only:.2f}× for the steps alone."]  # fmt: skip
    if "ray_predict_s" in result:
        stages = result["ray_predict_stages_s"]
        lines += [
            "",
            f"Whole prediction (rollout, restoration, foot contact, resampling): "
            f"{result['local_predict_s']:.1f} s in one process, "
            f"{result['ray_predict_s']:.1f} s on Ray with {t} tiles "
            f"(**{result['local_predict_s'] / result['ray_predict_s']:.2f}×**; start "
            f"{stages['start']:.1f} s, steps {stages['simulate']:.1f} s, gather "
            f"{stages['gather']:.1f} s, restoration {stages['restore']:.1f} s); bitwise "
            f"the local result: {'yes' if result['ray_predict_identical'] else 'NO'}.",
        ]
    lines += ["", f"Per tile ({t} tiles, first run):", "",
              "| tile | step compute ms | messages ms | owned | ghosts | bytes sent / step "
              "(median, max) |", "|---|---|---|---|---|---|"]  # fmt: skip
    for row in result[f"ray_simulate_{t}"][0]["tiles"]:
        lines.append(f"| {row['tile']} | {row['compute_ms']:.1f} | {row['messages_ms']:.2f} | "
                     f"{row['owned']:.0f} | {row['ghosts']:.0f} | {row['sent_bytes']:.0f}, "
                     f"{row['max_sent_bytes']:.0f} |")  # fmt: skip
    p, over = model["params"], result["ray_overheads"]
    scan = ", ".join(f"{q['people']:,}: {q['compute_ms']:.1f} ms" for q in result["compute_scan"])
    lines += ["", f"One tile in one process (no Ray), median step compute by people: {scan}."]
    lines += ["", f"Ray on this machine: an empty actor round trip {over['round_trip_ms']:.2f} ms,"
              f" submitting one task {over['submit_ms']:.3f} ms (medians of 200).", "",
              "Model parameters from these runs: a tile's step t0 + c·M with "
              f"t0 = {p['compute_fixed_ms']:.2f} ms and c = {p['compute_per_person_step_us']:.1f} "
              "µs per person-step (owned or ghost), per-step latency "
              f"L = {p['step_latency_ms']:.1f} ms, driver submit s = {p['submit_ms']:.3f} ms per "
              f"task, halo {p['halo_m']:.2f} m, {p['ghost_bytes']} bytes per ghost, density "
              f"{p['density_per_m2']:.2f} people/m².", "",
              f"Projection ({CORES} cores per machine, one tile per core, square tiles):", "",
              "| people | machines | tiles | tile side m | owned | ghosts | compute ms | "
              "border KiB/step | driver ms | step ms | speed-up |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in model["rows"]:
        lines.append(f"| {r['people']:,} | {r['machines']} | {r['tiles']} | {r['tile_m']:.1f} | "
                     f"{r['owned']:,.0f} | {r['ghosts']:,.0f} | {r['compute_ms']:.2f} | "
                     f"{r['border_kib']:.1f} | {r['driver_ms']:.2f} | {r['step_ms']:.2f} | "
                     f"{r['speed_up']:.1f}× |")  # fmt: skip
    return "\n".join(lines)


def write_doc(text: str) -> None:
    doc = DOC.read_text()
    if BEGIN not in doc or END not in doc:
        raise SystemExit(f"{DOC}: no {BEGIN} … {END} section")
    head, rest = doc.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    DOC.write_text(f"{head}{BEGIN}\n{text}\n{END}{tail}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--models", default=str(ROOT / "models"), help="model folder (default: %(default)s)"
    )
    ap.add_argument(
        "--people", type=int, default=10_000, help="people in the crowd (default: %(default)s)"
    )
    ap.add_argument(
        "--frames", type=int, default=120, help="frames at 60 fps (default: %(default)s)"
    )
    ap.add_argument(
        "--tiles",
        type=int,
        default=2,
        help="tiles of the multi-tile Ray run (default: %(default)s)",
    )
    ap.add_argument(
        "--cpus", type=int, default=2, help="CPUs of the local cluster (default: %(default)s)"
    )
    ap.add_argument("--address", help="Join this Ray cluster instead (host:port).")
    ap.add_argument(
        "--repeats", type=int, default=1, help="runs of each measurement (default: %(default)s)"
    )
    ap.add_argument("--whole", action="store_true", help="Also the whole prediction.")
    ap.add_argument("--json", help="Write the measurements here.")
    ap.add_argument("--docs", action="store_true", help="Rewrite the section of SCALING.md.")
    ap.add_argument("--smoke", action="store_true", help="300 people, 20 frames, no files.")
    ap.add_argument("--report", help="Measure nothing: the tables from this JSON of a run.")
    args = ap.parse_args()
    if args.report:
        result = json.loads(Path(args.report).read_text())
        result["cost_model"] = cost_model(result)
        text = markdown(result, result["cost_model"])
        print(text)
        Path(args.report).write_text(json.dumps(result, indent=1) + "\n")
        if args.docs:
            write_doc(text)
        return 0
    if args.smoke:
        args.people, args.frames, args.json, args.docs = 300, 20, None, False
    before = os.getloadavg()
    result = measure(args)
    result["load_average"] = {"before": [round(v, 2) for v in before],
                              "after": [round(v, 2) for v in os.getloadavg()]}  # fmt: skip
    commit = git_state(ROOT, short=True)
    result.update({
        "date": datetime.date.today().isoformat(), "commit": commit,
        "command": script_command(__file__, sys.argv[1:]),
        "machine": machine_line(),
    })  # fmt: skip
    model = cost_model(result)
    result["cost_model"] = model
    text = markdown(result, model)
    print(text)
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    if args.docs:
        write_doc(text)
    ok = all(r["identical"] for t in (1, args.tiles) for r in result[f"ray_simulate_{t}"])
    return 0 if ok and result.get("ray_predict_identical", True) else 1


if __name__ == "__main__":
    sys.exit(main())
