"""Time LDP inference (numpy + onnxruntime only) and print medians over repeats.

    python scripts/bench/benchmark_inference.py --models models/ [--data ../shared/data/fzj_push] \
        [--repeats 5] [--people 13] [--spacing 0.35] [--json out/benchmark.json]

``docs/benchmark_inference.json``, which ``scripts/reports/make_results.py --benchmark`` turns into
the speed section of docs/RESULTS.md, is refreshed with
``python scripts/bench/benchmark_inference.py --models models/ --repeats 5 --json
docs/benchmark_inference.json`` (on an otherwise idle machine).

Three workloads, each run once untimed (warm-up) and then ``--repeats`` times:

* a synthetic line of ``--people`` (13) people, 0.35 m apart along +x (the walking
  direction), built by repeating the people of an eval group row trial; the trial's push
  acts on the person at the back, as in the recordings;
* a single person (the first single-person eval trial);
* the full eval split (single and group trials, in split order).

Each prediction is timed in three stages: ``prepare`` (``batch_trials``: checks and the
IPM mapping of the trial), ``rollout`` (the IPM simulation with the ONNX learned forces)
and ``restore`` (the two restoration CVAEs, frame by frame). Reported: seconds per
predicted frame (one frame = one 1/60 s step of the whole scene, every person) and per
trial, as median [min, max] over the repeats; machine facts and the peak resident memory.
The paper reports 0.19 s per frame for 13 people on a GPU (spec §7). The onnxruntime
sessions use one thread each (``ldp_core.runtime.model_files``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from ldp_core.bvh import Motion
from ldp_core.data import Trial, add_data_argument, load_trials, resolve_data_dir
from ldp_core.errors import LDPError, SceneError, one_line_errors
from ldp_core.fileio import write_atomic
from ldp_core.physics.inputs import batch_trials
from ldp_core.physics.rollout import rollout
from ldp_core.provenance import machine
from ldp_core.skeleton import ANKLES

STAGES = ("prepare", "rollout", "restore")
PAPER_SECONDS_PER_FRAME_13 = 0.19  # spec §7, GPU, 13 people
DEFAULT_SOURCE = "group/row_2/3"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="benchmark_inference.py", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--models", required=True, help="model folder (holds ldp.json)")
    add_data_argument(parser)
    parser.add_argument(
        "--repeats",
        type=int,
        default=5,
        help="timed runs per workload, >= 1 (default: %(default)s)",
    )
    parser.add_argument(
        "--people", type=int, default=13, help="people in the synthetic line (default: %(default)s)"
    )
    parser.add_argument(
        "--spacing", type=float, default=0.35, help="line spacing in m (default: %(default)s)"
    )
    parser.add_argument(
        "--source",
        default=DEFAULT_SOURCE,
        help="eval group trial whose people fill the line (default: %(default)s)",
    )
    parser.add_argument("--json", metavar="FILE", help="also write every timing as JSON")
    return parser


# ----------------------------------------------------------------------------- scenes


def line_scene(source: Trial, people: int, spacing: float) -> Trial:
    """A line of ``people`` along +x, ``spacing`` m apart at frame 0, from ``source``'s people.

    Person k is ``source`` person ``k mod N`` (motion, mass) moved rigidly so that their
    frame-0 ankle midpoint lies ``k·spacing`` m in front of person 0's, on person 0's y.
    Person 0 keeps the source's push. Shapes as in ``Trial``.
    """
    if people < 1 or not spacing > 0:
        raise SceneError(
            f"line scene: expected people >= 1 and spacing > 0 m, got {people}, {spacing}"
        )
    feet = 0.5 * (source.positions[:, 0, ANKLES[0]] + source.positions[:, 0, ANKLES[1]])
    start = feet[0, :2]
    motions, positions, masses, files, subjects = [], [], [], [], []
    for k in range(people):
        src = k % source.num_people
        shift = np.zeros(3)
        shift[:2] = start + np.array([k * spacing, 0.0]) - feet[src, :2]
        m = source.motions[src]
        motions.append(Motion(m.offsets, m.root_positions + shift, m.rotations, m.frame_time))
        positions.append(source.positions[src] + shift)
        masses.append(source.masses[src])
        files.append(f"line/{k}_{source.files[src].rsplit('/', 1)[-1]}")
        subjects.append(source.subjects[src])
    return dataclasses.replace(
        source,
        name=f"line of {people} from {source.name}",
        files=tuple(files),
        subjects=tuple(subjects),
        masses=np.array(masses),
        motions=tuple(motions),
        positions=np.stack(positions),
    )


# ----------------------------------------------------------------------------- timing


def time_prediction(predictor, trial: Trial) -> dict[str, float]:
    """Seconds of each stage of one prediction (the steps of ``LDPTrialPredictor.predict``)."""
    t0 = time.perf_counter()
    batch = batch_trials([trial])
    t1 = time.perf_counter()
    forces = predictor.forces[trial.scenario]
    out = rollout(batch.inputs, trial.num_frames - 1, forces, predictor.physics(trial.scenario))
    t2 = time.perf_counter()
    n = trial.num_people
    first = [
        Motion(m.offsets, m.root_positions[:1], m.rotations[:1], m.frame_time)
        for m in trial.motions
    ]
    motions = predictor.restorer.restore(
        first, out.q[0, :n], out.rod[0, :n], batch.cart_height[0, :n]
    )
    t3 = time.perf_counter()
    if len(motions) != n or not all(np.isfinite(m.root_positions).all() for m in motions):
        raise LDPError(f"{trial.name}: the prediction is not finite; timings would be meaningless")
    return {"prepare": t1 - t0, "rollout": t2 - t1, "restore": t3 - t2}


def run_workload(predictor, trials: list[Trial], repeats: int) -> list[dict[str, float]]:
    """One untimed warm-up pass, then ``repeats`` timed passes: per pass, seconds per stage
    summed over ``trials``."""
    for trial in trials:
        time_prediction(predictor, trial)
    passes = []
    for _ in range(repeats):
        total = dict.fromkeys(STAGES, 0.0)
        for trial in trials:
            for stage, seconds in time_prediction(predictor, trial).items():
                total[stage] += seconds
        total["total"] = sum(total[s] for s in STAGES)
        passes.append(total)
    return passes


def summarise(passes: list[dict[str, float]], frames: int, trials: int) -> dict:
    """Median / min / max over passes of seconds per predicted frame and per trial."""
    out = {}
    for stage in (*STAGES, "total"):
        values = [p[stage] for p in passes]
        out[stage] = {
            unit: {
                "median": statistics.median(values) / count,
                "min": min(values) / count,
                "max": max(values) / count,
            }
            for unit, count in (("per_frame", frames), ("per_trial", trials))
        }
    return out


def workload_result(name: str, trials: list[Trial], passes: list[dict[str, float]]) -> dict:
    """Timings of one workload with its size (people, trials, predicted frames)."""
    frames = sum(t.num_frames - 1 for t in trials)
    return {
        "workload": name,
        "people": max(t.num_people for t in trials),
        "trials": len(trials),
        "frames": frames,
        "person_frames": sum((t.num_frames - 1) * t.num_people for t in trials),
        "seconds": summarise(passes, frames, len(trials)),
        "passes": passes,
        "peak_memory_mib": peak_memory_mib(),
    }


def peak_memory_mib() -> float:
    """Peak resident set size of this process so far (Linux reports KiB, macOS bytes)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024 * 1024) if sys.platform == "darwin" else peak / 1024


# ----------------------------------------------------------------------------- report


def machine_info(models: str) -> dict:
    """``provenance.machine()`` and what this benchmark adds: usable cores, load, threads."""
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    return {
        **machine(),
        "usable_cores": usable,
        "load_average_1_5_15": [round(v, 2) for v in os.getloadavg()],
        "onnxruntime_providers": ["CPUExecutionProvider"],
        "onnxruntime_threads_per_session": 1,
        "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"),
        "model_onnx_kib": round(sum(f.stat().st_size for f in Path(models).glob("*.onnx")) / 1024),
    }


def _cell(stat: dict, digits: int) -> str:
    return f"{stat['median']:.{digits}f} [{stat['min']:.{digits}f}, {stat['max']:.{digits}f}]"


def render(results: list[dict], info: dict, load_seconds: list[float], args) -> str:
    lines = [
        f"LDP inference benchmark: model {args.models}, {args.repeats} timed repeats per "
        "workload after one warm-up; median [min, max] in seconds",
        "machine: " + ", ".join(f"{k} {v}" for k, v in info.items()),
        f"load_predictor: {statistics.median(load_seconds):.3f} s "
        f"[{min(load_seconds):.3f}, {max(load_seconds):.3f}] (checks, SHA-256, sessions)",
        "",
        f"{'workload':<34} {'people':>6} {'trials':>6} {'frames':>6}  {'stage':<8} "
        f"{'s per predicted frame':>30}  {'s per trial':>26}",
    ]
    for r in results:
        for stage in (*STAGES, "total"):
            s = r["seconds"][stage]
            lines.append(
                f"{r['workload']:<34} {r['people']:>6} {r['trials']:>6} {r['frames']:>6}  "
                f"{stage:<8} {_cell(s['per_frame'], 5):>30}  {_cell(s['per_trial'], 4):>26}"
            )
        lines.append(f"{'':<34} peak resident memory so far: {r['peak_memory_mib']:.0f} MiB")
    line = results[0]["seconds"]["total"]["per_frame"]["median"]
    lines += [
        "",
        f"paper (spec §7): {PAPER_SECONDS_PER_FRAME_13} s per frame for 13 people on a GPU; "
        f"here {line:.4f} s per frame for {results[0]['people']} people "
        f"(rollout + restoration + prepare) on {info['usable_cores']} CPU core(s) "
        "available, 1 onnxruntime thread.",
        f"peak resident memory: {peak_memory_mib():.0f} MiB (whole process, data included)",
    ]
    return "\n".join(lines)


@one_line_errors("benchmark_inference")
def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.repeats < 1:
        _parser().error("--repeats must be at least 1")
    log = lambda message: print(message, file=sys.stderr, flush=True)  # noqa: E731
    from ldp_core.runtime.predictor import load_predictor

    data_dir = resolve_data_dir(args.data)
    predictor = load_predictor(args.models)
    single = load_trials(data_dir, "single", "eval")
    group = load_trials(data_dir, "group", "eval")
    source = next((t for t in group if t.name == args.source), None)
    if source is None:
        raise SceneError(
            f"--source {args.source!r} is not an eval group trial; "
            f"choose one of {[t.name for t in group]}"
        )
    load_seconds = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        load_predictor(args.models)
        load_seconds.append(time.perf_counter() - start)
    line = line_scene(source, args.people, args.spacing)
    workloads = [
        (f"line of {args.people}, {args.spacing} m apart", [line]),
        (f"single person ({single[0].name.rsplit('/', 1)[-1]})", [single[0]]),
        ("eval split, single", single),
        ("eval split, group", group),
    ]
    results = []
    for name, trials in workloads:
        log(f"[benchmark] {name}: {len(trials)} trial(s)")
        results.append(workload_result(name, trials, run_workload(predictor, trials, args.repeats)))
    # The whole split: pass i of the single trials plus pass i of the group trials.
    both = [
        {k: a[k] + b[k] for k in a}
        for a, b in zip(results[2]["passes"], results[3]["passes"], strict=True)
    ]
    results.append(workload_result("eval split, all", single + group, both))
    info = machine_info(args.models)
    print(render(results, info, load_seconds, args))
    if args.json:
        path = Path(args.json)
        report = {"models": str(args.models), "repeats": args.repeats, "machine": info}
        report["load_predictor_seconds"] = load_seconds
        report |= {"workloads": results, "peak_memory_mib": peak_memory_mib()}
        write_atomic(path, json.dumps(report, indent=1) + "\n", what="the benchmark JSON")
        log(f"[benchmark] wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
