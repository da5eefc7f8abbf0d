"""``ldp predict`` and ``ldp scene-from-trial`` (registered by ``ldp_core.cli``).

``ldp predict SCENE.json --out DIR [--model DIR] [--plot] [--no-foot-contact]
[--overwrite] [--threads N] [--engine ray [--address A] [--tiles K] [--ray-cpus N]]``
predicts a scene (in this process, or in spatial tiles on Ray: ``distributed.engine``) and
writes DIR atomically (``predict_io``: DIR is checked and locked before any work, replaced
only if it is an earlier ldp output, and its motion checked before anything is written);
progress goes to stderr. ``ldp scene-from-trial --data D --trial NAME --out scene.json
[--overwrite]`` writes a dataset trial as a scene with ``generalized`` pushes.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .data import add_data_argument
from .errors import DataError, LDPError, SceneError


def add_parsers(commands) -> None:
    """Add the ``predict`` and ``scene-from-trial`` sub-commands to ``commands``."""
    pr = commands.add_parser("predict", help="Predict an artist scene (docs/SCENES.md).")
    pr.add_argument("scene", help="Scene file (JSON, version 1).")
    pr.add_argument("--out", required=True, help="Output folder (written atomically).")
    pr.add_argument("--model", help="Model folder with ldp.json (default: the shipped models/).")
    pr.add_argument("--plot", action="store_true", help="Also write forces.png and preview.png.")
    pr.add_argument("--no-foot-contact", action="store_true", help="Skip the foot cleanup.")
    pr.add_argument(
        "--overwrite",
        action="store_true",
        help="Replace --out if it is an earlier output of ldp predict (and holds nothing else).",
    )
    pr.add_argument(
        "--threads",
        type=int,
        default=1,
        help="Threads for restoring the bodies (default 1); the output does not depend on it.",
    )
    pr.add_argument(
        "--engine",
        choices=("local", "ray"),
        default="local",
        help="local: this process; ray: spatial tiles on a Ray cluster (docs/SCALING.md; "
        "default: %(default)s).",
    )
    pr.add_argument("--address", help="Ray: join this cluster (host:port); default: a local one.")
    pr.add_argument("--tiles", type=int, help="Ray: number of tiles (default: one per CPU).")
    pr.add_argument("--ray-cpus", type=int, help="Ray: CPUs of the local cluster (default: all).")
    pr.set_defaults(run=_predict)
    sf = commands.add_parser("scene-from-trial", help="Write an FZJ Push trial as a scene file.")
    add_data_argument(sf)
    sf.add_argument("--trial", required=True, help="Trial name, e.g. single/X05/Tue_04_p_01_w_X-05")
    sf.add_argument("--out", required=True, help="Scene file to write (.json).")
    sf.add_argument("--overwrite", action="store_true", help="Replace an existing --out file.")
    sf.set_defaults(run=_scene_from_trial)


class _Progress:
    """Progress lines on stderr, ``[stage] pct% (done/total)``: at most two a second, and
    always the last of each stage. ``progress(done, total)`` reports the prediction;
    ``progress.stage(stage, done, total)`` the files and pictures (``write_outputs``);
    ``progress.load(done, total)`` the people as the scene loads, once that has taken 0.5 s
    (a large crowd; a small scene loads silently)."""

    def __init__(self) -> None:
        self.last = 0.0
        self.start = time.monotonic()

    def load(self, done: int, total: int) -> None:
        if time.monotonic() - self.start > 0.5:
            self.stage("load", done, total)

    def __call__(self, done: int, total: int) -> bool:
        self.stage("predict", done, total)
        return True

    def stage(self, stage: str, done: int, total: int) -> None:
        now = time.monotonic()
        if done == total or now - self.last > 0.5:
            self.last = now
            print(
                f"[{stage}] {100 * done // max(total, 1):3d}% ({done}/{total})",
                file=sys.stderr,
                flush=True,
            )


def _predict(args: argparse.Namespace) -> int:
    from .predict import ScenePredictor
    from .predict_io import reserve_output, write_outputs
    from .scene import load_scene

    out = Path(args.out)
    ray_only = [f"--{k.replace('_', '-')}" for k in ("address", "tiles", "ray_cpus")
                if getattr(args, k) is not None]  # fmt: skip
    if args.engine == "local" and ray_only:
        raise LDPError(f"{', '.join(ray_only)}: only with --engine ray")
    if args.engine == "ray" and args.threads != 1:
        raise LDPError("--threads is for --engine local (the ray engine runs one actor per tile)")
    if args.plot:
        from .plots import require_matplotlib

        require_matplotlib()
    progress = _Progress()
    with reserve_output(out, args.overwrite) as held:
        scene = load_scene(args.scene, progress=progress.load)
        if args.engine == "ray":
            from .distributed.engine import predict_ray

            prediction = predict_ray(scene, args.model, args.tiles, args.address, args.ray_cpus,
                                     not args.no_foot_contact, progress)  # fmt: skip
        else:
            predictor = ScenePredictor(
                args.model, foot_contact=not args.no_foot_contact, threads=args.threads
            )
            try:  # predict checks the push limits with the model set's own presets first
                prediction = predictor.predict(scene, progress=progress)
            except SceneError as exc:
                if str(exc).startswith("scene: "):  # a field of the scene, named
                    raise
                raise SceneError(  # from inside the rollout or the body: say what it means
                    f"the prediction failed ({exc}): the scene asks more than the physics can "
                    'honour (softer pushes, more space; docs/SCENES.md "Limits"); nothing was '
                    "written"
                ) from None
        write_outputs(prediction, out, args.overwrite, args.plot, held, progress.stage)
    for name, row in prediction.summary()["people"].items():
        rest = row["time_to_rest_s"]
        if row["pushes"] == 0 and rest == 0.0:
            state = "never moved"
        else:
            state = "never" if rest is None else f"{rest:.2f} s after the last push"
        print(
            f"{name}: travel {row['travel_m']:.3f} m, peak speed {row['peak_speed_m_s']:.2f} "
            f"m/s, at rest {state}"
        )
    count = len(prediction.names)
    print(
        f"wrote {out}/ ({count} BVH file{'s' if count != 1 else ''}, forces.npz, summary.json"
        f"{', forces.png, preview.png' if args.plot else ''})",
        file=sys.stderr,
    )
    return 0


def _scene_from_trial(args: argparse.Namespace) -> int:
    from .data import load_trials, resolve_data_dir
    from .fileio import write_atomic
    from .predict_io import scene_from_trial

    out = Path(args.out)
    if out.is_dir():
        raise DataError(f"--out {out} is a folder; give a scene file name, e.g. {out}/scene.json")
    if (out.exists() or out.is_symlink()) and not args.overwrite:
        raise DataError(f"--out {out} exists (use --overwrite to replace it)")
    data_dir = resolve_data_dir(args.data)
    scenario = args.trial.split("/", 1)[0]
    if scenario not in ("single", "group"):
        raise DataError(f"--trial {args.trial!r}: expected single/... or group/...")
    trials = {t.name: t for t in load_trials(data_dir, scenario)}
    if args.trial not in trials:
        raise DataError(f"--trial {args.trial!r}: no such trial in {data_dir}/{scenario}")
    scene = scene_from_trial(trials[args.trial], data_dir, args.out)
    if out.exists() and not args.overwrite:  # appeared meanwhile
        raise DataError(f"--out {out} exists (use --overwrite to replace it)")
    write_atomic(out, json.dumps(scene, indent=1) + "\n", what="scene")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0
