"""IPM-stage runs over several seeds: validation statistics of one training variant.

    .venv/bin/python scripts/studies/seeds.py --data ../shared/data/fzj_push --name full_single \
        --seeds 0 1 2 --threads 1 --restoration-from models/ --json docs/seeds.json

Trains the single-person IPM stage (``ldp_core.training.train_ipm``, the settings of
``TrainConfig().single`` unless overridden) once per seed as ``ldp train`` does: with the
shipped recipe on every training trial for its fixed stop (``TrainConfig.single_fit``
"all": no validation numbers for that stage), with ``--fraction`` < 1 on the fit trials of
``carve_validation``, recording each seed's validation hipADE / hipFDE (m, IPM rollout, at
the checkpoint its rule chooses) with the whole validation history. ``--group`` also
fine-tunes the group copy (stage 2) per seed.

With ``--restoration-from DIR`` every seed becomes a loadable model set under
``<runs>/<name>/seed_<k>/`` (git-ignored): the seed's IPM networks with the four
restoration networks copied from DIR (they take its run id; the group networks are a copy
of the single-person ones unless ``--group``), and the runtime predictor scores it on the
validation trials and, for the results page only, on the eval split (MPJPE, hipADE, hipFDE,
FSE; foot-contact cleanup on). Nothing is chosen on the eval numbers.

The result is stored under ``--name`` in ``--json`` (other names in the file are kept):
the settings, the command, each seed and the mean ± std (sample standard deviation).
``--rescore`` trains nothing: it scores the stored seed sets again with the current code
and the restoration of ``--restoration-from`` (after a restoration or cleanup change).
"""

from __future__ import annotations

import argparse
import copy
import datetime as dt
import json
import shutil
import statistics
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

from ldp_core.data import add_data_argument, load_trials, resolve_data_dir
from ldp_core.errors import one_line_errors
from ldp_core.fileio import write_atomic
from ldp_core.provenance import script_command

REPO_ROOT = Path(__file__).resolve().parents[2]
METRIC_KEYS = ("mpjpe", "hip_ade", "hip_fde", "mble", "fse")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="seeds.py", description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    parser.add_argument("--name", required=True, help="name of the variant in the JSON")
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=[0, 1, 2],
        help="training seeds (default: %(default)s)",
    )
    parser.add_argument(
        "--fraction",
        type=float,
        default=1.0,
        help="share of fit trials used (default: %(default)s)",
    )
    parser.add_argument("--iterations", type=int, help="single stage iterations")
    parser.add_argument("--horizons", type=int, nargs="+", help="rollout horizon curriculum")
    parser.add_argument("--weight-decay", type=float, help="AdamW weight decay")
    parser.add_argument("--select-fde-weight", type=float, help="checkpoint: ADE + w·FDE")
    parser.add_argument("--input-noise", type=float,
                        help="sigma of the training noise on the state inputs (0 = off; "
                        "default: the recipe's)")  # fmt: skip
    parser.add_argument("--single-fit", choices=("carve", "all"),
                        help="single-person IPM: the carve's fit trials with a checkpoint, "
                        "or every training trial with a fixed stop (default: the "
                        "recipe's)")  # fmt: skip
    parser.add_argument("--stop-iteration", type=int,
                        help="single-person IPM: keep this iteration (0 = choose on the carve; "
                        "no weight average; default: the recipe's)")  # fmt: skip
    parser.add_argument("--group", action="store_true", help="also train the group stage")
    parser.add_argument("--restoration-from", help="model folder whose restoration to use")
    parser.add_argument(
        "--runs", default="runs/seeds", help="folder of the seed model sets (default: %(default)s)"
    )
    parser.add_argument(
        "--threads", type=int, default=1, help="torch CPU threads (default: %(default)s)"
    )
    parser.add_argument("--json", required=True, help="JSON file to add the variant to")
    parser.add_argument("--rescore", action="store_true",
                        help="no training: score the stored seed sets of --name again with "
                        "the restoration of --restoration-from")  # fmt: skip
    return parser


def train_config(args):
    """``TrainConfig`` for ``--fraction`` (``TrainConfig.data_efficiency``) with the
    command line's single-stage overrides."""
    from ldp_core.training.pipeline import TrainConfig

    base = TrainConfig().data_efficiency(args.fraction)
    top = {} if getattr(args, "single_fit", None) is None else {"single_fit": args.single_fit}
    return replace(base, single=stage_config(args, base.single), **top)


def stage_config(args, cfg=None):
    """The single-person IPM settings of ``TrainConfig`` (or ``cfg``) with the command
    line's overrides."""
    if cfg is None:
        cfg = train_config(args).single
    overrides = {
        "iterations": args.iterations,
        "horizons": tuple(args.horizons) if args.horizons else None,
        "weight_decay": args.weight_decay,
        "select_fde_weight": args.select_fde_weight,
        "input_noise": args.input_noise,
    }
    if getattr(args, "stop_iteration", None) is not None:
        overrides.update(stop_iteration=args.stop_iteration, average_from=0)
    return replace(cfg, **{k: v for k, v in overrides.items() if v is not None})


def export_with_restoration(out_dir: Path, nets, group_nets, source: Path, config) -> Path:
    """A loadable model set: these IPM networks and the restoration files of ``source``."""
    from ldp_core.runtime.model_files import read_sidecar, with_sidecars
    from ldp_core.runtime.restoration import MODEL_FILES
    from ldp_core.training.export_ipm import export_model_set
    from ldp_core.training.pipeline import _jsonable

    out_dir.mkdir(parents=True, exist_ok=True)
    for file in with_sidecars(MODEL_FILES.values()):
        shutil.copyfile(source / file, out_dir / file)
    sidecar = read_sidecar(out_dir / MODEL_FILES["lower_decoder"])
    training_config = _jsonable(asdict(config))
    training_config["restoration"] = sidecar["meta"]["config"]
    meta = {
        "training_config": training_config,
        "data_hash": sidecar["meta"]["data_hash"],
        "restoration_from": str(source),
    }
    sets = {"single": (nets, config.single.physics), "group": (group_nets, config.group.physics)}
    return export_model_set(out_dir, sets, meta)


def _metrics(trials, predictor) -> dict:
    from ldp_core.evaluate import evaluate

    m = evaluate(trials, predictor)["metrics"]
    return {k: m[k] for k in (*METRIC_KEYS, "person_frames")}


def run_seed(seed: int, args, data_dir: Path, log) -> dict:
    import torch

    from ldp_core.training.ipm_model import IPMNets
    from ldp_core.training.pipeline import single_stage_trials
    from ldp_core.training.splits import carve_validation
    from ldp_core.training.train_ipm import train_rollouts

    torch.manual_seed(seed)
    torch.set_num_threads(args.threads)
    start = time.time()
    config = replace(train_config(args), seed=seed, threads=args.threads)
    split = {
        s: carve_validation(load_trials(data_dir, s, "train"), args.fraction)
        for s in ("single", "group")
    }
    split["single"] = single_stage_trials(config.single_fit, *split["single"])  # as train_all
    nets = IPMNets(config.nets)
    tag = f"{args.name} seed {seed}"
    single = train_rollouts(nets, *split["single"], replace(config.single, seed=seed), log=log,
                            tag=tag)  # fmt: skip
    out = {"seed": seed, "single_fit": config.single_fit, "single": _ipm_summary(single)}
    group_nets = copy.deepcopy(nets)
    if args.group:
        from ldp_core.training.pipeline import group_start_nets

        single_carve = carve_validation(load_trials(data_dir, "single", "train"), args.fraction)
        group_nets, group_start = group_start_nets(config, nets, *single_carve, log=log)
        if group_start is not None:
            out["group_start"] = _ipm_summary(group_start)
        group = train_rollouts(group_nets, *split["group"], replace(config.group, seed=seed),
                               log=log, tag=f"{tag} group")  # fmt: skip
        out["group"] = _ipm_summary(group)
    if args.restoration_from:
        folder = Path(args.runs) / args.name / f"seed_{seed}"
        export_with_restoration(folder, nets, group_nets, Path(args.restoration_from), config)
        out["evaluation"] = evaluate_set(folder, data_dir, args.group)
    out["seconds"] = time.time() - start
    log(f"[{tag}] {json.dumps({k: v for k, v in out.items() if k != 'single'})[:300]}")
    return out


def _ipm_summary(history: dict) -> dict:
    """The chosen checkpoint's validation errors, and what each checkpoint rule (hipADE
    alone, hipADE + hipFDE) would have chosen from the same run's history."""
    best = history["best_iteration"]
    fde = dict(history["val_fde"])
    if not history["val_hip"]:  # fitted every training trial: no validation numbers
        return {"best_iteration": best, "val_hip_ade": None, "val_hip_fde": None, "rules": {},
                "seconds": history["seconds"], "history": {}}  # fmt: skip
    rules = {}
    for rule, weight in (("ade", 0.0), ("ade_plus_fde", 1.0)):
        it, ade = min(history["val_hip"], key=lambda p: p[1] + weight * fde[p[0]])
        rules[rule] = {"iteration": it, "val_hip_ade": ade, "val_hip_fde": fde[it]}
    return {
        "best_iteration": best,
        "val_hip_ade": history["best_val_hip"],
        "val_hip_fde": fde[best],
        "rules": rules,
        "seconds": history["seconds"],
        "history": {"val_hip_ade": history["val_hip"], "val_hip_fde": history["val_fde"]},
    }


def evaluate_set(folder: Path, data_dir: Path, group: bool, restoration: Path | None = None):
    """Runtime scores of a seed's model set: validation trials, and the eval split.
    ``restoration``: score with the restoration networks of that folder instead."""
    from ldp_core.runtime.predictor import load_predictor
    from ldp_core.training.splits import carve_validation

    predictor = load_predictor(folder, restoration=restoration)
    out = {}
    for scenario in ("single", "group") if group else ("single",):
        _, val = carve_validation(load_trials(data_dir, scenario, "train"))
        out[scenario] = {
            "validation": _metrics(val, predictor),
            "eval": _metrics(load_trials(data_dir, scenario, "eval"), predictor),
        }
    return out


def frozen_reference(data_dir: Path) -> dict:
    """The frozen pose on the same single-person trials (validation and eval split)."""
    from ldp_core.evaluate import FrozenPredictor
    from ldp_core.training.splits import carve_validation

    _, val = carve_validation(load_trials(data_dir, "single", "train"))
    eval_trials = load_trials(data_dir, "single", "eval")
    frozen = FrozenPredictor()
    return {"single": {"validation": _metrics(val, frozen), "eval": _metrics(eval_trials, frozen)}}


def mean_std(values: list[float]) -> dict:
    """``{"mean", "std", "n"}``; std is the sample standard deviation (0 for one value)."""
    std = statistics.stdev(values) if len(values) > 1 else 0.0
    return {"mean": statistics.fmean(values), "std": std, "n": len(values)}


def summarise(seeds: list[dict]) -> dict:
    """Mean ± std over the seeds of every recorded number."""
    out = {}
    for stage in ("single", "group"):
        if all(stage in s and s[stage]["val_hip_ade"] is not None for s in seeds):
            out[stage] = {
                k: mean_std([s[stage][k] for s in seeds]) for k in ("val_hip_ade", "val_hip_fde")
            }
    if all("evaluation" in s for s in seeds):
        evaluation: dict = {}
        for scenario, parts in seeds[0]["evaluation"].items():
            evaluation[scenario] = {
                part: {
                    k: mean_std([s["evaluation"][scenario][part][k] for s in seeds])
                    for k in METRIC_KEYS
                }
                for part in parts
            }
        out["evaluation"] = evaluation
    return out


def rescore(args, argv: list[str], log) -> int:
    """Score the stored seed model sets of ``--name`` again with the current code and the
    restoration of ``--restoration-from`` (no training); keeps each seed's IPM record."""
    path = Path(args.json)
    document = json.loads(path.read_text()) if path.is_file() else {}
    variant = document.get("variants", {}).get(args.name)
    if variant is None or not args.restoration_from:
        print(f"seeds: error: --rescore needs --restoration-from and the variant {args.name!r} "
              f"in {path}", file=sys.stderr)  # fmt: skip
        return 2
    data_dir = resolve_data_dir(args.data)
    for seed in variant["seeds"]:
        folder = Path(args.runs) / args.name / f"seed_{seed['seed']}"
        seed["evaluation"] = evaluate_set(folder, data_dir, variant["group"],
                                          Path(args.restoration_from))  # fmt: skip
        log(f"[{args.name} seed {seed['seed']}] rescored")
    variant["summary"] = summarise(variant["seeds"])
    variant["restoration_from"] = args.restoration_from
    variant["rescored"] = {
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "command": script_command(__file__, argv),
    }
    document["frozen"] = frozen_reference(data_dir)
    write_atomic(path, json.dumps(document, indent=1) + "\n", what="the seeds JSON")
    log(f"rescored {args.name} in {path}")
    return 0


@one_line_errors("seeds")
def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser().parse_args(argv)
    log = lambda message: print(message, file=sys.stderr, flush=True)  # noqa: E731
    if not 0 < args.fraction <= 1:
        print("seeds: error: --fraction must be in (0, 1]", file=sys.stderr)
        return 2
    start = time.time()
    if args.rescore:
        return rescore(args, argv, log)
    data_dir = resolve_data_dir(args.data)
    seeds = [run_seed(seed, args, data_dir, log) for seed in args.seeds]
    path = Path(args.json)
    document = json.loads(path.read_text()) if path.is_file() else {"format_version": 1}
    document["frozen"] = frozen_reference(data_dir)
    document.setdefault("variants", {})[args.name] = {
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "command": script_command(__file__, argv),
        "fraction": args.fraction,
        "group": args.group,
        "restoration_from": args.restoration_from,
        "single_config": json.loads(json.dumps(asdict(stage_config(args)), default=str)),
        "seconds": time.time() - start,
        "summary": summarise(seeds),
        "seeds": seeds,
    }
    write_atomic(path, json.dumps(document, indent=1) + "\n", what="the seeds JSON")
    log(f"wrote {args.name} into {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
