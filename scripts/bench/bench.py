"""Speed and crowd scale of artist-scene prediction: ms per frame against the number of people.

    python scripts/bench/bench.py --models models/ --json docs/performance.json --docs
    python scripts/bench/bench.py --smoke --out-dir /tmp/bench   # tiny N, a few frames (the test)

For each N (default 1, 13, 100, 1000, 10000) one child process builds a crowd — rows along
+x, people 0.4 m apart, rows 0.55 m apart, ±3 cm and ±10° jitter, 60–90 kg, one person in
40 pushed forward from the back of a row (medium and strong presets), 300 frames at 60 fps
— writes it as a scene file, loads it (``load_scene``) and predicts it ``--repeats`` times
(``--repeats-large`` from 1000 people on) with ``ScenePredictor.predict`` on one thread after an
untimed warm-up. Printed per N: the median ms per frame of the whole prediction (IPM,
restoration, foot contact, resampling) and its split — physics (the rollout without its
networks), each network (onnxruntime ``run`` time), restoration (its numpy part), foot
contact, the rest — reading the scene and writing the outputs (``write_outputs``), and
the child's peak resident memory. Also: the whole ``ldp predict`` process for 13, 100 and
1000 people, those of ``--people`` (start-up, model checks and writing the outputs included;
``--repeats`` runs, ``--repeats-large`` from 1000 on); ``--threads-people`` (1000) predicted with
one and two threads, with the speed-up and whether the outputs are bitwise identical; and
the neighbour search (cell grid, dense pass, scipy's k-d tree when installed). With
``--docs`` it writes docs/PERFORMANCE.md (keeping its "Blender bake" section) and the plot
docs/img/performance.png (needs matplotlib). The machine is named in the output; quote
medians of runs on a quiet machine.
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_report import render_markdown, render_plot, table  # this room's page writer

from ldp_core.crowd import crowd_scene
from ldp_core.errors import LDPError
from ldp_core.provenance import git_state, machine, script_command

ROOT = Path(__file__).resolve().parents[2]

PAPER_MS_13 = 190.0  # spec §7: 0.19 s per frame for 13 people on a GPU
NETWORKS = ("rod_length", "lower_sampler", "lower_decoder", "upper_sampler", "upper_decoder")
IPM_NETWORKS = ("self_force", "rod_length", "interaction")


class _Clock:
    """Seconds per label, summed over calls of wrapped functions."""

    def __init__(self) -> None:
        self.sums: dict[str, float] = {}

    def wrap(self, label: str, fn):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.sums[label] = self.sums.get(label, 0.0) + time.perf_counter() - start

        return timed


def _instrument(predictor, clock: _Clock) -> None:
    import ldp_core.predict as predict_module
    import ldp_core.runtime.body_stage as body_stage

    for forces in predictor.core.forces.values():
        for part in IPM_NETWORKS:
            model = getattr(forces, {"rod_length": "rod_model"}.get(part, f"{part}_model"))
            if model is not None:  # the artist stage has its self-force alone
                model.run = clock.wrap(part, model.run)
    for role, model in predictor.core.restorer.models.items():
        model.run = clock.wrap(role, model.run)
    predict_module.rollout = clock.wrap("rollout", predict_module.rollout)
    for name in ("clean_motion", "place_feet"):  # the feet of the body stage
        setattr(body_stage, name, clock.wrap("foot_contact", getattr(body_stage, name)))
    restorer = predictor.core.restorer
    restorer.restore = clock.wrap("restore", restorer.restore)


def _digest(prediction) -> str:
    h = hashlib.sha256()
    for arr in (prediction.q, prediction.qd, prediction.rod, *prediction.forces.values()):
        h.update(np.ascontiguousarray(arr).tobytes())
    for name in prediction.names:
        m = prediction.motions[name]
        h.update(m.rotations.tobytes() + m.root_positions.tobytes())
    return h.hexdigest()


def _peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def worker(args) -> dict:
    """Measure one N in this process (see the module docstring)."""
    from ldp_core.predict import ScenePredictor
    from ldp_core.predict_io import write_outputs
    from ldp_core.scene import load_scene

    n, frames = args.worker, args.frames
    repeats = args.repeats if n < 1000 else args.repeats_large
    tmp = Path(tempfile.mkdtemp(prefix="ldp_bench_"))
    path = tmp / "scene.json"
    path.write_text(json.dumps(crowd_scene(n, frames)))
    start = time.perf_counter()
    scene = load_scene(path)
    read_s = time.perf_counter() - start
    predictor = ScenePredictor(args.models)
    clock = _Clock()
    _instrument(predictor, clock)
    warm = load_scene(crowd_scene(min(n, 100), min(frames, 5)))  # onnxruntime's first calls
    predictor.predict(warm)
    runs = []
    for k in range(repeats):
        clock.sums = {}
        start = time.perf_counter()
        prediction = predictor.predict(scene)
        whole = time.perf_counter() - start
        runs.append({"whole": whole, **clock.sums})
        digest = _digest(prediction)
        if k < repeats - 1:
            del prediction  # one prediction in memory at a time
    start = time.perf_counter()
    write_outputs(prediction, tmp / "out")
    write_s = time.perf_counter() - start
    del prediction
    result = {"people": n, "frames": frames, "repeats": repeats, "runs": runs,
              "read_s": read_s, "write_s": write_s, "peak_mib": _peak_mib(),
              "digest": digest, "pairs": None}  # fmt: skip
    if n == args.threads_people:
        two = ScenePredictor(args.models, threads=2)
        two.predict(warm)
        times, digests = [], []
        for _ in range(repeats):
            start = time.perf_counter()
            pred = two.predict(scene)
            times.append(time.perf_counter() - start)
            digests.append(_digest(pred))
            del pred
        result["threads2"] = {"whole": times, "identical": all(d == digest for d in digests)}
    return result


#: crowds whose whole ``ldp predict`` process is timed (those of ``--people`` among them)
PROCESS_PEOPLE = (13, 100, 1000)


def process_time(args, people: int, repeats: int) -> list[float]:
    """Wall seconds of whole ``ldp predict`` processes (start-up, load, predict, write)."""
    tmp = Path(tempfile.mkdtemp(prefix="ldp_bench_proc_"))
    scene = tmp / "scene.json"
    scene.write_text(json.dumps(crowd_scene(people, args.frames)))
    ldp = Path(sys.executable).parent / "ldp"
    command = [str(ldp)] if ldp.is_file() else [sys.executable, "-m", "ldp_core.cli"]
    times = []
    for k in range(repeats):
        start = time.perf_counter()
        done = subprocess.run(
            [*command, "predict", str(scene), "--out", str(tmp / f"out{k}"), "--model",
             str(args.models)], capture_output=True, text=True, cwd=tmp,
        )  # fmt: skip
        times.append(time.perf_counter() - start)
        if done.returncode != 0:
            raise LDPError(f"ldp predict failed: {done.stderr.strip()[-500:]}")
    return times


def neighbour_search(people_list, repeats: int = 5) -> list[dict]:
    """Median ms of one neighbour search on the benchmark formation, by method."""
    from ldp_core.physics.neighbours import dense_neighbours, find_neighbours

    try:
        from scipy.spatial import cKDTree
    except ImportError:
        cKDTree = None  # noqa: N806

    def kdtree(xy):  # the same sorted lists from scipy's pairs
        pairs = cKDTree(xy).query_pairs(0.5, output_type="ndarray")
        both = np.concatenate([pairs, pairs[:, ::-1]])
        return np.sort(both[:, 0] * len(xy) + both[:, 1])

    rows = []
    for n in people_list:
        scene = crowd_scene(n, 2)
        xy = np.array([p["position_m"] for p in scene["people"]], dtype=np.float64)
        row = {"people": n}
        methods = {"grid": find_neighbours, "dense": dense_neighbours, "kdtree": kdtree}
        for name, fn in methods.items():
            if (name == "dense" and n > 3000) or (name == "kdtree" and cKDTree is None):
                row[name] = None
                continue
            fn(xy)
            times = []
            for _ in range(repeats):
                start = time.perf_counter()
                fn(xy)
                times.append(time.perf_counter() - start)
            row[name] = 1e3 * statistics.median(times)
        row["pairs"] = int(find_neighbours(xy).pairs.shape[0])
        rows.append(row)
    return rows


def summarise(result: dict) -> dict:
    """Median ms per frame of the whole prediction and of each part."""
    frames, runs = result["frames"], result["runs"]

    def med(key):
        return 1e3 * statistics.median(r.get(key, 0.0) for r in runs) / frames

    parts = {name: med(name) for name in (*IPM_NETWORKS, *NETWORKS[1:])}
    ipm_nets = sum(med(k) for k in IPM_NETWORKS)
    rest_nets = sum(med(k) for k in NETWORKS[1:])
    whole = med("whole")
    out = {"whole": whole, "min": 1e3 * min(r["whole"] for r in runs) / frames,
           "max": 1e3 * max(r["whole"] for r in runs) / frames,
           "physics": med("rollout") - ipm_nets, **parts,
           "restoration": med("restore") - rest_nets,
           "foot_contact": med("foot_contact")}  # fmt: skip
    out["other"] = whole - sum(out[k] for k in out if k not in ("whole", "min", "max"))
    out["read"] = 1e3 * result["read_s"] / frames
    out["write"] = 1e3 * result["write_s"] / frames
    return out


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bench.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--models", type=Path, default=ROOT / "models", help="model folder (default: %(default)s)"
    )
    parser.add_argument(
        "--people", default="1,13,100,1000,10000", help="comma-separated N (default: %(default)s)"
    )
    parser.add_argument(
        "--frames", type=int, default=300, help="frames at 60 fps, >= 2 (default: %(default)s)"
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="timed predictions per N < 1000 (default: %(default)s)",
    )
    parser.add_argument(
        "--repeats-large", type=int, default=1, help="... per N >= 1000 (default: %(default)s)"
    )
    parser.add_argument(
        "--threads-people",
        type=int,
        default=1000,
        help="N of the 2-thread run (default: %(default)s)",
    )
    parser.add_argument("--json", type=Path, help="write all measurements as JSON")
    parser.add_argument("--docs", action="store_true", help="write PERFORMANCE.md and the plot")
    parser.add_argument(
        "--out-dir",
        type=Path,
        default=ROOT / "docs",
        help="folder for --docs (default: %(default)s)",
    )
    parser.add_argument("--smoke", action="store_true", help="N = 1, 13, 60; 12 frames; once")
    parser.add_argument(
        "--write-scene",
        type=Path,
        metavar="FILE",
        help="measure nothing: write the benchmark crowd of the first --people N and --frames "
        "as a scene file (e.g. for ldp predict --engine ray) and exit",
    )
    parser.add_argument("--worker", type=int, help=argparse.SUPPRESS)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.smoke:
        args.people, args.frames, args.repeats, args.repeats_large = "1,13,60", 12, 1, 1
        args.threads_people = 60
    if args.frames < 2 or args.repeats < 1 or args.repeats_large < 1:
        raise SystemExit("bench.py: --frames must be >= 2 and --repeats >= 1")
    if args.worker is not None:
        print(json.dumps(worker(args)))
        return 0
    people = [int(p) for p in args.people.split(",")]
    if args.write_scene is not None:
        args.write_scene.parent.mkdir(parents=True, exist_ok=True)
        args.write_scene.write_text(json.dumps(crowd_scene(people[0], args.frames)) + "\n")
        print(f"wrote {args.write_scene} ({people[0]} people, {args.frames} frames)")
        return 0
    args.models = args.models.resolve()
    load_before = os.getloadavg()
    process = []
    for n in [n for n in PROCESS_PEOPLE if n in people] or people[:1]:
        print(f"[bench] ldp predict processes, {n} people ...", file=sys.stderr, flush=True)
        repeats = args.repeats if n < 1000 else args.repeats_large
        process.append({"people": n, "seconds": process_time(args, n, repeats)})
    search = neighbour_search([n for n in people if n >= 13] or people)
    command = [sys.executable, str(Path(__file__).resolve()), "--models", str(args.models),
               "--frames", str(args.frames), "--repeats", str(args.repeats),
               "--repeats-large", str(args.repeats_large),
               "--threads-people", str(args.threads_people)]  # fmt: skip
    results = []
    for n in people:
        print(f"[bench] {n} people × {args.frames} frames ...", file=sys.stderr, flush=True)
        done = subprocess.run([*command, "--worker", str(n)], capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"bench.py: the run with {n} people failed:\n{done.stderr[-2000:]}")
        results.append(json.loads(done.stdout.strip().splitlines()[-1]))
    report = {"date": datetime.date.today().isoformat(), "commit": git_state(ROOT, short=True),
              "command": script_command(__file__, argv or sys.argv[1:]),
              "machine": machine(), "frames": args.frames, "results": results,
              "summary": {str(r["people"]): summarise(r) for r in results},
              "process": process,
              "neighbour_search": search,
              "load_average": [round(x, 2) for x in (*load_before, *os.getloadavg())]}  # fmt: skip

    print(table(report))
    if args.json:
        args.json.write_text(json.dumps(report, indent=1) + "\n")
    if args.docs:
        render_plot(report, args.out_dir / "img" / "performance.png")
        page = args.out_dir / "PERFORMANCE.md"
        old = page.read_text(encoding="utf-8") if page.is_file() else ""
        page.write_text(render_markdown(report, old), encoding="utf-8")
        print(f"wrote {page} and {args.out_dir / 'img' / 'performance.png'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
