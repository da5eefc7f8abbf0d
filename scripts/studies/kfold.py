"""k-fold cross-validation of the single-person IPM stage over the training split.

    .venv/bin/python scripts/studies/kfold.py --data ../shared/data/fzj_push --variant noise \
        --threads 1 --json docs/kfold.json
    .venv/bin/python scripts/studies/kfold.py --table --json docs/kfold.json --doc docs/TRAINING.md

The folds are the carve rule of ``ldp_core/training/splits.py`` at every offset: trial i
of each subject (in split.json order) belongs to fold i mod k, so each fold holds every
subject and, with k = 4, fold 1 *is* the validation carve. Only the single-person
trials of the training split are dealt; the eval split is never read.

Fold j runs a recipe (``--variant``, the single IPM stage of ``TrainConfig`` through
``train_ipm.train_rollouts``, as ``seeds.py`` runs it) on the trials of the other folds
and is scored on its own trials. ``--select held-out`` (default) keeps the recipe as it
ships: fit on every other fold, the checkpoint chosen on the held-out fold as the
recipe chooses on its carve (fold 1 of k = 4 has the shipped fit and validation trials),
and the last iteration's held-out errors recorded beside it (no choice made on the fold).
``--select inner`` chooses the checkpoint on a carve of the other folds instead
(``carve_validation``), leaving the held-out fold untouched, at the cost of fewer fit
trials. The restoration is not retrained: every fold's IPM networks become a loadable
set under ``<runs>/<variant>/fold_<j>/`` (git-ignored) with the four restoration networks
of ``--restoration-from`` (trained on all training trials, so the fold's MPJPE is not a
held-out number for the body; hipADE / hipFDE are: the restored root sits on the IPM hip).
``--reuse`` scores folders that already hold a fold's set instead of training them.
A variant with ``--select inner`` is stored as ``<variant>-inner``.

Scores on the held-out trials (m): the benchmark protocol's metrics (``evaluate``:
MPJPE, hipADE, hipFDE, MBLE; FSE in cm; foot-contact cleanup on) of the chosen
checkpoint, and of the frozen pose; mean ± std (sample std) over the folds. The variant
is stored under its name in ``--json`` (other variants are kept) with the command,
commit and date.
"""

from __future__ import annotations

import argparse
import copy
import datetime as dt
import json
import math
import sys
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import NamedTuple, TypeVar

from seeds import export_with_restoration, mean_std

from ldp_core.data import add_data_argument, load_trials, resolve_data_dir
from ldp_core.errors import DataError, one_line_errors
from ldp_core.fileio import write_atomic
from ldp_core.provenance import display_path, git_state, script_command

T = TypeVar("T")
REPO_ROOT = Path(__file__).resolve().parents[2]
METRIC_KEYS = ("mpjpe", "hip_ade", "hip_fde", "mble", "fse")
RECORD = "kfold_training.json"  # a fold folder's training record (what --reuse checks)
BEGIN, END = "<!-- kfold tables: begin -->", "<!-- kfold tables: end -->"


class Variant(NamedTuple):
    """A recipe choice: ``IPMTrainConfig`` overrides (a NamedTuple, not a dataclass: the
    tests load this script without registering it)."""

    description: str
    overrides: dict = {}  # never mutated


VARIANTS = {
    "baseline": Variant(
        "the single-person IPM recipe without input noise (shipped until the noise recipe: "
        "TrainConfig().single with input_noise 0)",
        overrides={"input_noise": 0.0},
    ),
    "noise": Variant(
        "baseline + Gaussian noise on the networks' state inputs during training "
        "(σ = 0.05 × input scale: 0.005 rad on θ, φ; 0.05 m/s, rad/s on the velocities)",
        overrides={"input_noise": 0.05},
    ),
    "noise025": Variant(
        "baseline + half the shipped input noise (σ = 0.025 × input scale)",
        overrides={"input_noise": 0.025},
    ),
    "noise10": Variant(
        "baseline + twice the shipped input noise (σ = 0.1 × input scale: 0.01 rad on θ, φ; "
        "0.1 m/s, rad/s on the velocities)",
        overrides={"input_noise": 0.1},
    ),
    "fixed380": Variant(
        "noise, stopped at iteration 380 of the 900-iteration schedule with no checkpoint "
        "choice (the smoothed minimum of the noise seeds' pooled fold-mean curve)",
        overrides={"input_noise": 0.05, "stop_iteration": 380},
    ),
    "swa": Variant(
        "noise, stopped at iteration 440 of the 900-iteration schedule, keeping the average "
        "of the weights of iterations 340-440 (no checkpoint choice); the shipped recipe",
        overrides={"input_noise": 0.05, "stop_iteration": 440, "average_from": 340},
    ),
    "swa600": Variant(
        "noise, stopped at iteration 600 of the 900-iteration schedule (the end of the "
        "horizon-60 third), keeping the average of the weights of iterations 340-600",
        overrides={"input_noise": 0.05, "stop_iteration": 600, "average_from": 340},
    ),
    "fde": Variant(
        "baseline, checkpoint chosen on hipADE + hipFDE",
        overrides={"input_noise": 0.0, "select_fde_weight": 1.0},
    ),
}


def _by_setting(trials: Sequence[T]) -> list[list[T]]:
    """Training trials grouped by subject / setting, groups and members in input order."""
    groups: dict[str, list] = defaultdict(list)
    for trial in trials:
        if trial.split != "train":
            raise DataError(f"k-fold takes training trials, got {trial.name} ({trial.split})")
        groups[trial.setting].append(trial)
    return list(groups.values())


def carve_folds(trials: Sequence[T], k: int) -> list[list[T]]:
    """The ``k`` folds of the carve rule: member i of each setting goes to fold i mod k.

    Deterministic (split.json order); every trial is in exactly one fold; with k = 4,
    fold ``splits.VALIDATION_OFFSET`` is ``carve_validation``'s validation list. Raises
    ``DataError`` for an eval-split trial or a k outside 2 … the smallest setting's size
    (every fold must hold every subject)."""
    groups = _by_setting(trials)
    smallest = min((len(g) for g in groups), default=0)
    if not 2 <= k <= smallest:
        raise DataError(f"--folds must be in 2 … {smallest} (trials of the smallest subject)")
    folds: list[list[T]] = [[] for _ in range(k)]
    for members in groups:
        for i, trial in enumerate(members):
            folds[i % k].append(trial)
    return folds


def fold_split(trials: Sequence[T], k: int, j: int, select: str = "held-out"):
    """``(fit, validation, held_out)`` of fold ``j``: ``held_out`` is fold j; ``held-out``
    selection validates on it, ``inner`` on ``carve_validation`` of the other folds."""
    from ldp_core.training.splits import carve_validation

    if not 0 <= j < k:
        raise DataError(f"--fold {j}: must be in 0 … {k - 1}")
    held = carve_folds(trials, k)[j]
    ids = {id(t) for t in held}
    rest = [t for members in _by_setting(trials) for t in members if id(t) not in ids]
    if select == "held-out":
        return rest, held, held
    fit, val = carve_validation(rest)
    return fit, val, held


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="kfold.py", description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    parser.add_argument("--variant", default="noise", choices=sorted(VARIANTS),
                        help="recipe to cross-validate (default: %(default)s)")  # fmt: skip
    parser.add_argument("--folds", type=int, default=4, help="k (default: %(default)s)")
    parser.add_argument("--fold", type=int, nargs="+", help="run these folds only (default: all)")
    parser.add_argument("--select", choices=("held-out", "inner"), default="held-out",
                        help="where the checkpoint is chosen (default: %(default)s)")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="training seed (default: %(default)s)")
    parser.add_argument(
        "--threads", type=int, default=1, help="torch CPU threads (default: %(default)s)"
    )
    parser.add_argument("--restoration-from", default="models",
                        help="model folder whose restoration the fold sets use "
                        "(default: %(default)s)")  # fmt: skip
    parser.add_argument(
        "--runs", default="runs/kfold", help="folder of the fold sets (default: %(default)s)"
    )
    parser.add_argument("--reuse", action="store_true", help="score existing fold sets")
    parser.add_argument("--smoke", action="store_true", help="tiny training (tests)")
    parser.add_argument("--json", required=True, help="JSON file to add the variant to")
    parser.add_argument("--table", action="store_true",
                        help="only print the Markdown tables of --json's variants")  # fmt: skip
    parser.add_argument("--doc", help="with --table: write the tables into this Markdown "
                        f"file, between its lines {BEGIN!r} and {END!r}")  # fmt: skip
    return parser


def entry_name(args) -> str:
    """The variant's name in the JSON and under ``--runs``: ``--variant``, with ``-inner``
    for ``--select inner`` and ``-seed<k>`` for a training seed other than 0 (selections
    and seeds of a recipe can stand side by side)."""
    name = args.variant + ("-inner" if args.select == "inner" else "")
    return name + (f"-seed{args.seed}" if args.seed else "")


def recipe(args):
    """``TrainConfig`` (or its smoke version) with the variant's single-stage overrides."""
    from ldp_core.training.pipeline import TrainConfig

    base = TrainConfig.smoke() if args.smoke else TrainConfig()
    # Variants start from the recipe's schedule with its checkpoint chosen on the held-out
    # fold (no fixed stop); a fixed-stop variant sets its own.
    unchosen = {"stop_iteration": 0, "average_from": 0}
    overrides = {**unchosen, **VARIANTS[args.variant].overrides}
    single = replace(base.single, **overrides, seed=args.seed)
    # (k-fold deals its own fit and held-out trials: the carve setting is not used)
    return replace(base, single=single, single_fit="carve", seed=args.seed, threads=args.threads)


def _metrics(trials, predictor) -> dict:
    from ldp_core.evaluate import evaluate

    m = evaluate(trials, predictor)["metrics"]
    return {k: m[k] for k in (*METRIC_KEYS, "person_frames")}


def train_fold(folder: Path, fit, val, config, args, tag: str, log) -> dict:
    """Train the single IPM stage on ``fit`` (checkpoint on ``val``), export the fold set
    into ``folder``; returns the training record (also written to ``folder / RECORD``)."""
    import torch

    from ldp_core.training.ipm_model import IPMNets
    from ldp_core.training.train_ipm import train_rollouts

    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    nets = IPMNets(config.nets)
    history = train_rollouts(nets, fit, val, config.single, log=log, tag=tag)
    export_with_restoration(folder, nets, copy.deepcopy(nets), Path(args.restoration_from),
                            config)  # fmt: skip
    record = {
        "variant": args.variant,
        "select": args.select,
        "fit_trials": [t.name for t in fit],
        "validation_trials": [t.name for t in val],
        "best_iteration": history["best_iteration"],
        "best_val_hip_ade": history["best_val_hip"],
        "seconds": history["seconds"],
        "history": {"val_hip_ade": history["val_hip"], "val_hip_fde": history["val_fde"]},
    }
    write_atomic(folder / RECORD, json.dumps(record, indent=1) + "\n", what="the fold record")
    return record


def run_fold(j: int, trials, config, args, log) -> dict:
    """Train (or with ``--reuse`` read) fold ``j`` and score it on its held-out trials."""
    from ldp_core.evaluate import FrozenPredictor
    from ldp_core.runtime.predictor import load_predictor

    fit, val, held = fold_split(trials, args.folds, j, args.select)
    folder = Path(args.runs) / entry_name(args) / f"fold_{j}"
    tag = f"kfold {entry_name(args)} fold {j}"
    if args.reuse and (folder / "ldp.json").is_file() and (folder / RECORD).is_file():
        record = json.loads((folder / RECORD).read_text())
        if record["fit_trials"] != [t.name for t in fit] or record["variant"] != args.variant:
            raise DataError(f"--reuse: {folder} was trained on other fit trials or another "
                            "variant (--folds, --select or --variant differ)")  # fmt: skip
        log(f"[{tag}] reusing {folder}")
        reused = True
    else:
        record = train_fold(folder, fit, val, config, args, tag, log)
        reused = False
    out = {
        "fold": j,
        "held_out_trials": [t.name for t in held],
        "fit_trials": len(fit),
        "validation_trials": len(val),
        "best_iteration": record["best_iteration"],
        "validation_hip_ade": record["best_val_hip_ade"],
        "training_seconds": record["seconds"],
        "reused": reused,
        "held_out": _metrics(held, load_predictor(folder)),
        "frozen": _metrics(held, FrozenPredictor()),
        "rules": checkpoint_rules(record["history"]),
        "history": record["history"],
    }
    m = out["held_out"]
    log(f"[{tag}] held-out ({len(held)} trials) hipADE {m['hip_ade']:.4f} "
        f"hipFDE {m['hip_fde']:.4f} MPJPE {m['mpjpe']:.4f} m")  # fmt: skip
    return out


#: Checkpoint rules scored from a run's validation history: score = hipADE + w · hipFDE
#: (``ade`` is the recipe's rule, ``IPMTrainConfig.select_fde_weight`` = 0), and the last
#: iteration (no choice).
RULES = {"ade": 0.0, "ade_plus_fde": 1.0, "last": None}


def checkpoint_rules(history: dict) -> dict:
    """``{rule: {"iteration", "hip_ade", "hip_fde"}}`` (m) of each of ``RULES`` on the
    validation history ``{"val_hip_ade": [(it, m)], "val_hip_fde": [(it, m)]}``; ties go
    to the earliest iteration, as ``train_rollouts`` keeps them."""
    fde = dict(map(tuple, history["val_hip_fde"]))
    out = {}
    for rule, weight in RULES.items():
        points = history["val_hip_ade"]
        it, ade = (
            points[-1] if weight is None else min(points, key=lambda p: p[1] + weight * fde[p[0]])
        )
        out[rule] = {"iteration": it, "hip_ade": ade, "hip_fde": fde[it]}
    return out


def summarise(folds: list[dict]) -> dict:
    """Mean ± std over the folds of the held-out, frozen and checkpoint-rule numbers."""
    return {
        "held_out": {k: mean_std([f["held_out"][k] for f in folds]) for k in METRIC_KEYS},
        "frozen": {k: mean_std([f["frozen"][k] for f in folds]) for k in METRIC_KEYS},
        "rules": {
            rule: {
                k: mean_std([f["rules"][rule][k] for f in folds]) for k in ("hip_ade", "hip_fde")
            }
            for rule in RULES
        },
    }


def _ms(stat: dict) -> str:
    return f"{stat['mean']:.4f} ± {stat['std']:.4f}"


def markdown_table(name: str, entry: dict) -> str:
    """One variant's folds as Markdown tables (m), mean ± std the last row: the chosen
    checkpoint's held-out scores; under held-out selection also the hip errors each
    checkpoint rule (``RULES``) would have given on the fold."""
    held = entry["select"] == "held-out" and not _fixed_stop(entry)
    if _fixed_stop(entry):
        how = f"a fixed stop at iteration {entry['single_config']['stop_iteration']}, no choice"
    else:
        how = f"checkpoint chosen on the {'held-out fold' if held else 'inner carve'}"
    rows = [
        f"`{name}` ({entry['k']} folds, {how}; m):",
        "",
        "| fold | held-out trials | checkpoint | hipADE | hipFDE | MPJPE "
        "| frozen hipADE | frozen hipFDE |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for f in entry["folds"]:
        m, frozen = f["held_out"], f["frozen"]
        rows.append(
            f"| {f['fold']} | {len(f['held_out_trials'])} | {f['best_iteration']} "
            f"| {m['hip_ade']:.4f} | {m['hip_fde']:.4f} | {m['mpjpe']:.4f} "
            f"| {frozen['hip_ade']:.4f} | {frozen['hip_fde']:.4f} |"
        )
    s = entry["summary"]
    rows.append(
        f"| mean ± std | | | {_ms(s['held_out']['hip_ade'])} | {_ms(s['held_out']['hip_fde'])} "
        f"| {_ms(s['held_out']['mpjpe'])} | {_ms(s['frozen']['hip_ade'])} "
        f"| {_ms(s['frozen']['hip_fde'])} |"
    )
    if held:
        rows += [
            "",
            f"`{name}`, checkpoint rules on the held-out fold (hipADE / hipFDE, m, at iteration):",
            "",
            "| fold | hipADE (the recipe's rule) | hipADE + hipFDE | last iteration |",
            "|---|---|---|---|",
        ]
        for f in entry["folds"]:
            cells = [f"{r['hip_ade']:.4f} / {r['hip_fde']:.4f} ({r['iteration']})"
                     for r in (f["rules"][rule] for rule in RULES)]  # fmt: skip
            rows.append(f"| {f['fold']} | " + " | ".join(cells) + " |")
        means = [
            f"{_ms(s['rules'][r]['hip_ade'])} / {_ms(s['rules'][r]['hip_fde'])}" for r in RULES
        ]
        rows.append("| mean ± std | " + " | ".join(means) + " |")
    return "\n".join(rows) + "\n"


def _seed_of(name: str) -> tuple[str, int]:
    """(recipe name, seed) of an entry name (``entry_name``)."""
    base, _, seed = name.rpartition("-seed")
    return (base, int(seed)) if base and seed.isdigit() else (name, 0)


def paired_table(variants: dict) -> str:
    """Each variant against ``baseline`` of the same seed and selection, fold by fold: the
    held-out hipADE difference (m; negative = the variant is better) and the number of
    folds it wins; '' when there is nothing to pair."""
    rows = []
    for name, entry in variants.items():
        recipe, seed = _seed_of(name)
        variant, _, select = recipe.partition("-")
        reference = variants.get(
            "baseline" + (f"-{select}" if select else "") + (f"-seed{seed}" if seed else "")
        )
        # A fixed-stop variant chose nothing on the fold; baseline chose its checkpoint there:
        # that pairing would favour baseline (``unchosen_table`` compares them fairly).
        if variant == "baseline" or reference is None or _fixed_stop(entry):
            continue
        ref = {f["fold"]: f for f in reference["folds"]}
        diffs = [(f["fold"], f["held_out"]["hip_ade"] - ref[f["fold"]]["held_out"]["hip_ade"],
                  f["held_out"]["hip_fde"] - ref[f["fold"]]["held_out"]["hip_fde"])
                 for f in entry["folds"] if f["fold"] in ref]  # fmt: skip
        if not diffs:
            continue
        cells = " ".join(f"{d:+.4f}" for _, d, _ in diffs)
        wins = sum(d < 0 for _, d, _ in diffs)
        mean_ade = sum(d for _, d, _ in diffs) / len(diffs)
        mean_fde = sum(e for _, _, e in diffs) / len(diffs)
        rows.append(f"| `{name}` | seed {seed} | {cells} | {mean_ade:+.4f} | {mean_fde:+.4f} "
                    f"| {wins} / {len(diffs)} |")  # fmt: skip
    if not rows:
        return ""
    head = [
        "Each variant against `baseline` of the same seed, fold by fold (held-out, m; negative",
        "= the variant is better):",
        "",
        "| variant | seed | hipADE difference per fold | mean hipADE difference "
        "| mean hipFDE difference | folds won (hipADE) |",
        "|---|---|---|---|---|---|",
    ]
    return "\n".join(head + rows) + "\n"


def fold_curves(entry: dict) -> tuple[list[dict], list[int]]:
    """Each fold's held-out hipADE curve ``{iteration: m}`` and the iterations every fold
    validated (sorted)."""
    curves = [dict(map(tuple, f["history"]["val_hip_ade"])) for f in entry["folds"]]
    common = sorted(set.intersection(*(set(c) for c in curves))) if curves else []
    return curves, common


def fold_mean_curve(entry: dict) -> list[tuple[int, float]]:
    """``[(iteration, mean held-out hipADE over the folds)]`` (m) at the iterations every
    fold validated: what a rule "stop at a fixed iteration" would score, the iteration
    chosen on the folds' mean rather than on each fold."""
    curves, common = fold_curves(entry)
    return [(it, sum(c[it] for c in curves) / len(curves)) for it in common]


def fixed_iteration_table(variants: dict) -> str:
    """Per variant: the iteration where the fold-mean held-out hipADE is lowest, that mean,
    and the mean at the last iteration; '' when no variant has folds."""
    rows = []
    for name, entry in variants.items():
        if _fixed_stop(entry):  # its curve is of the raw weights, not of what it keeps
            continue
        curve = [(it, m) for it, m in fold_mean_curve(entry) if it > 0]
        if not curve:
            continue
        best = min(curve, key=lambda p: _worst_if_nan(p[1]))
        rows.append(
            f"| `{name}` | {best[0]} | {best[1]:.4f} | {curve[-1][0]} | {curve[-1][1]:.4f} |"
        )
    if not rows:
        return ""
    head = [
        "A fixed stopping iteration, chosen on the folds' mean curve (held-out hipADE averaged",
        "over the folds at each validated iteration, m; no choice made per fold):",
        "",
        "| variant | best iteration of the mean curve | its mean hipADE | last iteration "
        "| its mean hipADE |",
        "|---|---|---|---|---|",
    ]
    return "\n".join(head + rows) + "\n"


def _worst_if_nan(value: float) -> float:
    """A validation error that is NaN (a rollout that blew up: baseline fold 0 at
    iteration 300) ranks last instead of making ``min`` depend on the order."""
    return math.inf if math.isnan(value) else value


def _fixed_stop(entry: dict) -> bool:
    return bool(entry.get("single_config", {}).get("stop_iteration"))


def unchosen_scores(entry: dict) -> dict[str, float]:
    """Held-out hipADE (m, mean over the folds) of rules that make no choice on the fold
    they are scored on: a fixed-stop variant's own held-out score (``stop``); for a variant
    whose checkpoint was chosen on the held-out fold, the last iteration (``last``) and the
    iteration chosen on the *other* folds' mean curve (``other folds``: leave one fold
    out, the honest version of ``fixed_iteration_table``)."""
    folds = entry["folds"]
    if _fixed_stop(entry):
        return {"stop": sum(f["held_out"]["hip_ade"] for f in folds) / len(folds)}
    curves, common = fold_curves(entry)
    common = [it for it in common if it > 0]
    if len(folds) < 2 or not common:
        return {}
    picked = []
    for k, own in enumerate(curves):
        others = [c for i, c in enumerate(curves) if i != k]
        it = min(common, key=lambda i: _worst_if_nan(sum(c[i] for c in others)))
        picked.append(own[it])
    return {"last": sum(c[common[-1]] for c in curves) / len(curves),
            "other folds": sum(picked) / len(picked)}  # fmt: skip


def unchosen_table(variants: dict) -> str:
    """Per recipe and rule (``unchosen_scores``), the fold-mean held-out hipADE of each
    seed and their mean ± std; '' when there is nothing to show."""
    by_recipe: dict[tuple[str, str], list[tuple[int, float]]] = defaultdict(list)
    for name, entry in variants.items():
        recipe, seed = _seed_of(name)
        for rule, value in unchosen_scores(entry).items():
            by_recipe[(recipe, rule)].append((seed, value))
    if not by_recipe:
        return ""
    rows = [
        "Held-out hipADE with no choice made on the fold it is scored on (m, the mean over",
        "the folds per seed; `stop`: a fixed-stop recipe; `last`: the last iteration;",
        "`other folds`: the iteration where the mean curve of the other folds is lowest):",
        "",
        "| recipe | rule | per seed | mean ± std over seeds |",
        "|---|---|---|---|",
    ]
    for (recipe, rule), values in by_recipe.items():
        values.sort()
        cells = ", ".join(f"{v:.4f} (seed {s})" for s, v in values)
        stat = mean_std([v for _, v in values])
        spread = f" ± {stat['std']:.4f}" if len(values) > 1 else ""
        rows.append(f"| `{recipe}` | {rule} | {cells} | {stat['mean']:.4f}{spread} |")
    return "\n".join(rows) + "\n"


def tables(document: dict) -> str:
    """The Markdown tables of every variant in a k-fold JSON document, then the paired
    comparison (``paired_table``) and the fixed-iteration rule (``fixed_iteration_table``)."""
    variants = document.get("variants", {})
    parts = [markdown_table(n, e) for n, e in variants.items()]
    extra = [t for t in (paired_table(variants), fixed_iteration_table(variants),
                         unchosen_table(variants)) if t]  # fmt: skip
    return "\n".join(parts + extra)


def into_doc(doc: str, text: str) -> str:
    """``doc`` with the lines between its ``BEGIN`` and ``END`` marker lines replaced by
    ``text``; ``DataError`` unless each marker is there once, in that order."""
    lines = doc.splitlines(keepends=True)
    marks = [[i for i, line in enumerate(lines) if line.strip() == m] for m in (BEGIN, END)]
    if [len(m) for m in marks] != [1, 1] or marks[0][0] > marks[1][0]:
        raise DataError(f"--doc: needs one line {BEGIN!r} and, after it, one line {END!r}")
    begin, end = marks[0][0], marks[1][0]
    return "".join([*lines[: begin + 1], "\n", text, "\n", *lines[end:]])


@one_line_errors("kfold")
def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser().parse_args(argv)
    log = lambda message: print(message, file=sys.stderr, flush=True)  # noqa: E731
    path = Path(args.json)
    if args.table:
        if not path.is_file():
            raise DataError(f"--json {path}: no such file")
        text = tables(json.loads(path.read_text()))
        if args.doc:
            write_atomic(Path(args.doc), into_doc(Path(args.doc).read_text(), text),
                         what="the document")  # fmt: skip
        else:
            print(text, end="")
        return 0
    if args.threads < 1:
        raise DataError("--threads must be at least 1")
    start = time.time()
    data_dir = resolve_data_dir(args.data)
    trials = load_trials(data_dir, "single", "train")
    carve_folds(trials, args.folds)  # checks --folds before anything trains
    config = recipe(args)
    chosen = args.fold if args.fold is not None else list(range(args.folds))
    folds = []
    for i, j in enumerate(chosen, 1):
        elapsed = time.time() - start
        log(f"[kfold {entry_name(args)}] fold {i}/{len(chosen)} (fold {j} of {args.folds}), "
            f"elapsed {elapsed // 60:.0f} min {elapsed % 60:.0f} s")  # fmt: skip
        folds.append(run_fold(j, trials, config, args, log))
    entry = {
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "commit": git_state(REPO_ROOT),
        "command": script_command(__file__, argv),
        "data_dir": display_path(data_dir),
        "description": VARIANTS[args.variant].description,
        "k": args.folds,
        "select": args.select,
        "seed": args.seed,
        "smoke": args.smoke,
        "restoration_from": display_path(Path(args.restoration_from)),
        "input_noise": config.single.input_noise,
        "single_config": json.loads(json.dumps(asdict(config.single), default=str)),
        "seconds": time.time() - start,
        "summary": summarise(folds),
        "folds": folds,
    }
    document = json.loads(path.read_text()) if path.is_file() else {"format_version": 1}
    document.setdefault("variants", {})[entry_name(args)] = entry
    write_atomic(path, json.dumps(document, indent=1) + "\n", what="the k-fold JSON")
    print(markdown_table(entry_name(args), entry), end="")
    log(f"wrote {entry_name(args)} into {path} ({entry['seconds'] / 60:.1f} min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
