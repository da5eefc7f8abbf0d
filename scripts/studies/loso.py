"""Leave-one-subject-out on the single-person data: train four folds, evaluate, write JSON.

    .venv/bin/python scripts/studies/loso.py --data ../shared/data/fzj_push --runs runs/loso \
        --threads 1 --json docs/loso.json

Each fold (``ldp_core.training.subject_folds``) trains on every single-person trial of
three subjects (validation carved from them) and is tested on every trial of the fourth
one, next to the frozen-pose baseline on the same trials. On the held-out subject's
eval-split trials the shipped model (``--models``, which saw that subject's training
trials) is evaluated too: the same trials by a model that knows the person and one that
does not. A fold's model folder goes to ``<runs>/fold_<subject>/`` (git-ignored);
``--reuse`` evaluates folders that already hold a model instead of training them again.
The JSON (metrics in m, FSE in cm) feeds the leave-one-subject-out section of
``docs/RESULTS.md`` (``scripts/reports/make_results.py --loso``).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

from ldp_core.data import add_data_argument, load_trials, resolve_data_dir
from ldp_core.errors import one_line_errors
from ldp_core.evaluate import FrozenPredictor, evaluate
from ldp_core.fileio import write_atomic
from ldp_core.provenance import display_path, git_state, script_command
from ldp_core.runtime.predictor import load_predictor

REPO_ROOT = Path(__file__).resolve().parents[2]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="loso.py", description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    parser.add_argument(
        "--runs", default="runs/loso", help="folder of the fold models (default: %(default)s)"
    )
    parser.add_argument(
        "--models", default="models", help="shipped model (reference rows) (default: %(default)s)"
    )
    parser.add_argument("--subjects", nargs="+", help="held-out subjects (default: all four)")
    parser.add_argument(
        "--threads", type=int, default=1, help="torch CPU threads (default: %(default)s)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="training seed of every fold (default: %(default)s)"
    )
    parser.add_argument(
        "--select-fde-weight", type=float, help="IPM checkpoint: validation hipADE + w·hipFDE"
    )
    parser.add_argument("--reuse", action="store_true", help="evaluate existing fold models")
    parser.add_argument("--smoke", action="store_true", help="tiny training (tests)")
    parser.add_argument("--json", required=True, help="output JSON file")
    return parser


def _metrics(trials, predictor) -> dict:
    result = evaluate(trials, predictor)
    return {"metrics": result["metrics"], "by_label": result["by_label"]}


def run_fold(data_dir: Path, subject: str, args, config, log) -> dict:
    """Train (unless reused) and evaluate the fold holding ``subject`` out."""
    from ldp_core.training.subject_folds import subject_fold, train_fold

    fold_dir = Path(args.runs) / f"fold_{subject}"
    trials = load_trials(data_dir, "single", None)
    fit, val, test = subject_fold(trials, subject)
    if args.reuse and (fold_dir / "ldp.json").is_file():
        summary = json.loads((fold_dir / "training_summary.json").read_text())
        log(f"[fold {subject}] reusing {fold_dir}")
    else:
        summary = train_fold(data_dir, subject, fold_dir, config, log=log)
    model = load_predictor(fold_dir)
    frozen = FrozenPredictor()
    test_eval = [t for t in test if t.split == "eval"]
    out = {
        "subject": subject,
        "fit_trials": len(fit),
        "validation_trials": len(val),
        "test_trials": len(test),
        "training_seconds": summary["seconds"],
        "best_val_hip": summary["stages"]["ipm_single"]["best_val_hip"],
        "best_iteration": summary["stages"]["ipm_single"]["best_iteration"],
        "restoration_validation": summary["stages"]["restoration"]["validation"],
        "all_trials": {"fold": _metrics(test, model), "frozen": _metrics(test, frozen)},
    }
    if test_eval:
        shipped = load_predictor(args.models)
        out["eval_trials"] = {
            "trials": len(test_eval),
            "fold": _metrics(test_eval, model),
            "shipped": _metrics(test_eval, shipped),
            "frozen": _metrics(test_eval, frozen),
        }
    m = out["all_trials"]["fold"]["metrics"]
    log(f"[fold {subject}] test MPJPE {m['mpjpe']:.4f} hipADE {m['hip_ade']:.4f} "
        f"hipFDE {m['hip_fde']:.4f} m")  # fmt: skip
    return out


@one_line_errors("loso")
def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser().parse_args(argv)
    log = lambda message: print(message, file=sys.stderr, flush=True)  # noqa: E731
    from ldp_core.training.subject_folds import SUBJECTS, FoldConfig

    config = FoldConfig.smoke() if args.smoke else FoldConfig()
    config = replace(config, seed=args.seed, threads=args.threads)
    if args.select_fde_weight is not None:
        single = replace(config.single, select_fde_weight=args.select_fde_weight)
        config = replace(config, single=single)
    start = time.time()
    data_dir = resolve_data_dir(args.data)
    folds = [run_fold(data_dir, s, args, config, log) for s in args.subjects or SUBJECTS]
    document = {
        "format_version": 1,
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "commit": git_state(REPO_ROOT),
        "command": script_command(__file__, argv),
        "data_dir": display_path(data_dir),
        "models": display_path(Path(args.models)),
        "config": json.loads(json.dumps(asdict(config), default=str)),
        "seconds": time.time() - start,
        "folds": folds,
    }
    write_atomic(Path(args.json), json.dumps(document, indent=1) + "\n", what="the LOSO JSON")
    log(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
