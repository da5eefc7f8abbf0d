"""Write docs/RESULTS.md (and docs/results.json) from evaluations run now, never from typed
numbers.

    .venv/bin/python scripts/reports/make_results.py --data ../shared/data/fzj_push \
        --models models/ \
        [--models-25 models/fraction_25/] [--training-log models/training_summary.json] \
        [--benchmark docs/benchmark_inference.json] --out docs/RESULTS.md

Runs ``ldp_core.evaluate.evaluate`` in-process on the eval split of both scenarios for the
frozen-pose baseline, the model in ``--models`` (when it holds ``ldp.json``; loaded with
``ldp_core.runtime.predictor.load_predictor``) and, when given, the 25 % data model. The
page states the date, the git commit and this command; the only numbers typed here are the
paper's reference rows of spec §7, labelled as such. Metrics in m, FSE in cm.

Beside the page it writes ``results.json`` (``--json`` to put it elsewhere): the same
evaluation results at full precision with the page's provenance, which
``tests/core/test_shipped_results.py`` reproduces from the shipped models. The speed
section needs ``--benchmark``, the JSON written by ``scripts/bench/benchmark_inference.py --json``.

When the figures folder (``--figures``, default ``img/`` beside ``--out``) holds PNG files,
written by ``scripts/reports/plot_results.py``, the page embeds them with relative links, with the
captions and provenance from that folder's ``index.json``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import hashlib
import json
import os
import platform
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from ldp_core.data import add_data_argument, load_trials, resolve_data_dir
from ldp_core.errors import LDPError, ModelError, one_line_errors
from ldp_core.evaluate import FrozenPredictor, TrialPredictor, evaluate
from ldp_core.fileio import write_atomic
from ldp_core.provenance import display_path, git_state, script_command

REPO_ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ("single", "group")
TITLES = {"single": "Single person", "group": "Group"}
MANIFEST = "ldp.json"
METRICS = (
    ("MPJPE m", "mpjpe"),
    ("hipADE m", "hip_ade"),
    ("hipFDE m", "hip_fde"),
    ("MBLE m", "mble"),
    ("FSE cm", "fse"),
)
#: Reference rows of spec §7 (eval split): MPJPE, hipADE, hipFDE, MBLE, FSE. The paper's FSE
#: uses an unstated threshold and unit, so it is not comparable with ours.
PAPER_ROWS = {
    "single": (
        ("paper: LDP", (0.097, 0.086, 0.171, 0.002, 0.131)),
        ("paper: best baseline (siMLPe)", (0.130, 0.117, 0.226, 0.006, 0.182)),
        ("spec §7: frozen pose (checked on the data)", (0.418, 0.412, 0.798, 0.0, 0.0)),
    ),
    "group": (
        ("paper: LDP", (0.106, 0.092, 0.218, 0.003, 0.069)),
        ("paper: best baseline (MRT)", (0.162, 0.140, 0.282, 0.010, 0.256)),
        ("spec §7: frozen pose (checked on the data)", (0.215, 0.199, 0.437, 0.0, 0.0)),
    ),
}
#: Paper: MPJPE of LDP trained on 25 % of the training data.
PAPER_25 = {"single": 0.207, "group": 0.139}
PAPER_FULL_MPJPE = {"single": 0.097, "group": 0.106}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="make_results.py", description="Evaluate and write docs/RESULTS.md."
    )
    add_data_argument(parser)
    parser.add_argument("--models", required=True, help="Model folder of the shipped model.")
    parser.add_argument("--models-25", help="Model folder trained on 25 %% of the training data.")
    parser.add_argument("--training-log", help="training_summary.json written by training.")
    parser.add_argument("--out", required=True, help="Markdown file to write.")
    parser.add_argument("--benchmark", help="JSON of scripts/bench/benchmark_inference.py --json.")
    parser.add_argument("--seeds", help="JSON of scripts/studies/seeds.py (seed statistics).")
    parser.add_argument(
        "--loso", nargs="+", help="JSON files of scripts/studies/loso.py (leave-one-subject-out)."
    )
    parser.add_argument("--save-json", metavar="DIR", help="Also write each evaluation's JSON.")
    parser.add_argument(
        "--json", metavar="FILE", help="Results as JSON (default: results.json beside --out)."
    )
    parser.add_argument(
        "--figures", metavar="DIR", help="PNG pictures to embed (default: img/ beside --out)."
    )
    return parser


# ----------------------------------------------------------------------------- provenance


def data_fingerprint(data_dir: Path) -> str:
    """SHA-256 of the data folder's MANIFEST.sha256, or a note that it has none."""
    manifest = data_dir / "MANIFEST.sha256"
    if not manifest.is_file():
        return "no MANIFEST.sha256"
    return hashlib.sha256(manifest.read_bytes()).hexdigest()


# ----------------------------------------------------------------------------- evaluation


def _load_model(model_dir: Path, foot_contact: bool = True) -> TrialPredictor:
    try:
        from ldp_core.runtime.predictor import load_predictor
    except ImportError as exc:
        raise ModelError(f"cannot import ldp_core.runtime.predictor: {exc}") from None
    return load_predictor(model_dir, foot_contact=foot_contact)


def build_predictors(
    model_dir: Path | None, model_25_dir: Path | None
) -> dict[str, TrialPredictor]:
    """The page's predictors in table order: the model with and without foot-contact
    cleanup, the 25 % model (each where its folder is given) and the frozen pose."""
    predictors: dict[str, TrialPredictor] = {}
    if model_dir is not None:
        predictors["model"] = _load_model(model_dir)
        predictors["model_raw"] = _load_model(model_dir, foot_contact=False)
    if model_25_dir is not None:
        predictors["model_25"] = _load_model(model_25_dir)
    predictors["frozen"] = FrozenPredictor()
    return predictors


def model_status(model_dir: str | None) -> tuple[Path | None, str]:
    """(folder, description) of a model folder; folder is None when it holds no model."""
    if model_dir is None:
        return None, "not requested"
    path = Path(model_dir)
    if path.is_file():
        raise ModelError(f"expected a model folder, got the file {path} (give its folder)")
    if not (path / MANIFEST).is_file():
        return None, f"not available ({path / MANIFEST} not found)"
    return path, f"{path}"


def run_evaluations(data_dir: Path, predictors: dict[str, TrialPredictor], log=None) -> dict:
    """``{scenario: {name: evaluate(...) result + "seconds"}}`` on the eval split."""
    results: dict[str, dict] = {}
    for scenario in SCENARIOS:
        trials = load_trials(data_dir, scenario, "eval")
        results[scenario] = {}
        for name, predictor in predictors.items():
            start = time.perf_counter()
            result = evaluate(trials, predictor)
            result["seconds"] = time.perf_counter() - start
            result["predictor"] = name
            results[scenario][name] = result
            if log is not None:
                log(f"[{scenario}] {name}: MPJPE {result['metrics']['mpjpe']:.4f} m")
    return results


# ----------------------------------------------------------------------------- rendering


def _num(value, digits: int = 3) -> str:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return "—" if value is None else str(value)
    if isinstance(value, int):
        return str(value)
    return f"{value:.{digits}f}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


def _measured_row(label: str, metrics: dict) -> list[str]:
    cells = [_num(metrics[key]) for _, key in METRICS]
    counts = [_num(metrics.get(k)) for k in ("trials", "sequences", "person_frames")]
    return [label, *cells, *counts]


def scenario_section(
    scenario: str, evals: dict, names: dict[str, str], seeds: dict | None = None
) -> list[str]:
    """The main table of one scenario: measured rows (with the seeds' mean ± std after the
    model, when ``seeds`` holds them), ground-truth FSE, paper rows."""
    header = ["", *(title for title, _ in METRICS), "trials", "people", "frames"]
    rows = [_measured_row(names[n], r["metrics"]) for n, r in evals.items()]
    if "model" in evals:
        rows[1:1] = seeds_headline_row(scenario, seeds)
    any_result = next(iter(evals.values()))["metrics"]
    gt = ["ground truth (recorded motion)", "—", "—", "—", "—"]
    gt += [_num(any_result["fse_ground_truth"]), "", "", ""]
    rows.append(gt)
    for label, values in PAPER_ROWS[scenario]:
        rows.append([label, *(_num(v) for v in values[:4]), f"{_num(values[4])}*", "", "", ""])
    if "model" not in evals:
        rows.insert(0, [names["model"], "not available", *[""] * (len(header) - 2)])
    return [f"## {TITLES[scenario]}", "", *_table(header, rows), ""]


def label_section(scenario: str, evals: dict, names: dict[str, str]) -> list[str]:
    """Weak / medium / strong breakdown of the measured predictors."""
    header = ["push", "predictor", *(t for t, _ in METRICS), "GT FSE cm", "trials", "people"]
    rows = []
    labels = list(next(iter(evals.values()))["by_label"])
    for label in labels:
        for name, result in evals.items():
            m = result["by_label"].get(label)
            if m is None:
                continue
            cells = [_num(m[key]) for _, key in METRICS]
            rows.append(
                [
                    label,
                    names[name],
                    *cells,
                    _num(m["fse_ground_truth"]),
                    _num(m["trials"]),
                    _num(m["sequences"]),
                ]
            )
    if not rows:
        return [f"No {scenario} eval trial carries a push label.", ""]
    return [f"### {TITLES[scenario]}: by push strength", "", *_table(header, rows), ""]


def efficiency_section(results: dict) -> list[str]:
    header = [
        "scenario",
        "this project: full data",
        "this project: 25 %",
        "paper: full data",
        "paper: 25 %",
    ]
    rows = []
    for scenario in SCENARIOS:
        evals = results[scenario]
        full = evals.get("model", {}).get("metrics", {}).get("mpjpe")
        quarter = evals.get("model_25", {}).get("metrics", {}).get("mpjpe")
        rows.append(
            [
                scenario,
                _num(full) if full is not None else "not available",
                _num(quarter) if quarter is not None else "not available",
                _num(PAPER_FULL_MPJPE[scenario]),
                _num(PAPER_25[scenario]),
            ]
        )
    return [
        "## Data efficiency (MPJPE m, eval split)",
        "",
        *_table(header, rows),
        "",
        "The 25 % model is trained with `ldp train --fraction 0.25` (validation trials "
        "unchanged; its settings: docs/TRAINING.md).",
        "",
        *quarter_vs_frozen(results),
    ]


def quarter_vs_frozen(results: dict) -> list[str]:
    """The 25 % model against standing still on every pose metric (eval split)."""
    rows = []
    for scenario in SCENARIOS:
        quarter = results[scenario].get("model_25", {}).get("metrics")
        frozen = results[scenario].get("frozen", {}).get("metrics")
        if quarter is None or frozen is None:
            continue
        for title, key in METRICS[:3]:
            ours, still = quarter[key], frozen[key]
            verdict = "better" if ours < still else "not better"
            rows.append([scenario, title, _num(ours), _num(still), verdict])
    if not rows:
        return []
    header = ["scenario", "metric", "25 % model", "frozen pose", "25 % model vs standing still"]
    return ["25 % model against standing still (eval split):", "", *_table(header, rows), ""]


def _pm(stat: dict | None, digits: int = 3) -> str:
    """``mean ± std`` of a ``{"mean", "std"}`` cell (sample std over seeds or folds)."""
    if not stat:
        return "—"
    return f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f}"


def _mean_std(values: Sequence[float]) -> dict:
    n = len(values)
    mean = sum(values) / n
    var = sum((v - mean) ** 2 for v in values) / (n - 1) if n > 1 else 0.0
    return {"mean": mean, "std": var**0.5, "n": n}


LOSO_KEYS = ("mpjpe", "hip_ade", "hip_fde", "fse")


def loso_section(loso: dict | None, source: str | None, heading: bool = True) -> list[str]:
    """Leave-one-subject-out folds of ``scripts/studies/loso.py`` (single person), per fold
    and mean; ``heading=False`` for a second variant under the same heading."""
    if not loso:
        return []
    folds = loso["folds"]
    header = ["held-out subject", "fit / val. / test trials", "frames",
              *(f"{t}" for t, k in METRICS if k in LOSO_KEYS),
              "frozen MPJPE m", "frozen hipADE m", "frozen hipFDE m"]  # fmt: skip
    rows, per_key = [], {k: [] for k in (*LOSO_KEYS, "frozen_mpjpe", "frozen_hip_ade",
                                         "frozen_hip_fde")}  # fmt: skip
    for fold in folds:
        m = fold["all_trials"]["fold"]["metrics"]
        f = fold["all_trials"]["frozen"]["metrics"]
        for k in LOSO_KEYS:
            per_key[k].append(m[k])
        for k in ("mpjpe", "hip_ade", "hip_fde"):
            per_key[f"frozen_{k}"].append(f[k])
        counts = f"{fold['fit_trials']} / {fold['validation_trials']} / {fold['test_trials']}"
        rows.append([fold["subject"], counts, _num(m["person_frames"]),
                     *(_num(m[k]) for k in LOSO_KEYS),
                     *(_num(f[k]) for k in ("mpjpe", "hip_ade", "hip_fde"))])  # fmt: skip
    stats = {k: _mean_std(v) for k, v in per_key.items()}
    frozen_means = [_pm(stats[f"frozen_{k}"]) for k in ("mpjpe", "hip_ade", "hip_fde")]
    means = [_pm(stats[k]) for k in LOSO_KEYS]
    rows.append([f"mean ± std over {len(folds)} folds", "", "", *means, *frozen_means])
    config = loso.get("config", {})
    single = config.get("single", {})
    minutes = [fold["training_seconds"] / 60 for fold in folds]
    weight = single.get("select_fde_weight") or 0.0
    rule = f"validation hipADE + {weight:g} × hipFDE" if weight else "validation hipADE"
    stop = single.get("stop_iteration") or 0
    if stop:  # the shipped recipe: no checkpoint choice
        average = single.get("average_from") or 0
        kept = f"the average of the weights of iterations {average}–{stop}" if average else (
            f"iteration {stop}")  # fmt: skip
        fitted = "every trial of the three" if config.get("single_fit") == "all" else (
            "the fit trials")  # fmt: skip
        rule = (
            f"none: a fixed stop, {kept} of the {single.get('iterations')}-iteration "
            f"schedule, fitted on {fitted}"
        )
    noise = single.get("input_noise") or 0.0
    title = "## Generalisation to new people (leave-one-subject-out, single person)"
    lines = [
        *([title, ""] if heading else []),
        f"From `{source}`, written by `{loso['command']}` at commit {loso['commit']}. Each fold "
        "trains on every single-person trial (train and eval split) of three subjects, with "
        "validation trials carved from them (for the restoration's epochs and any IPM "
        "checkpoint), and is tested on every trial of the fourth subject, whom its training "
        "never saw. Reduced budget "
        f"(`ldp_core/training/subject_folds.py`): the single-person IPM stage "
        f"({single.get('iterations')}-iteration schedule, input noise σ {noise:g}) and the "
        "restoration trained on the fold's single-person sequences only (shipped: single and "
        f"group sequences); no group stage. Training took {min(minutes):.1f}–"
        f"{max(minutes):.1f} min per fold. Mean ± std: over the folds (sample std), each "
        f"fold's numbers pooled over its person-frames. IPM checkpoint rule: {rule}.",
        "",
        *_table(header, rows),
        "",
    ]
    eval_rows = []
    for fold in folds:
        part = fold.get("eval_trials")
        if not part:
            continue
        cell = lambda name, part=part: " / ".join(  # noqa: E731
            _num(part[name]["metrics"][k]) for k in ("mpjpe", "hip_ade", "hip_fde")
        )
        eval_rows.append([fold["subject"], _num(part["trials"]), cell("fold"), cell("shipped"),
                          cell("frozen")])  # fmt: skip
    if eval_rows:
        lines += [
            "The held-out subject's eval-split trials, MPJPE / hipADE / hipFDE (m): the fold "
            f"model (never saw the person) against the shipped model `{loso.get('models')}` "
            "(trained on that person's training-split trials, full budget) and the frozen pose:",
            "",
            *_table(
                ["subject", "trials", "fold model", "shipped model", "frozen pose"], eval_rows
            ),  # fmt: skip
            "",
        ]
    return lines


#: The seeds variant whose eval mean ± std joins the headline tables: the shipped recipe
#: (``scripts/studies/seeds.py --name swa --group``: both IPM stages per seed, the fixed stop).
HEADLINE_SEEDS = "swa"


def seeds_headline_row(scenario: str, seeds: dict | None) -> list[list[str]]:
    """The headline table's row of the seeds' eval mean ± std, where ``seeds`` has one."""
    variant = (seeds or {}).get("variants", {}).get(HEADLINE_SEEDS)
    ev = (variant or {}).get("summary", {}).get("evaluation", {}).get(scenario, {}).get("eval")
    if not ev:
        return []
    n = ev["mpjpe"]["n"]
    cells = [_pm(ev.get(k)) if k in ev else "—" for _, k in METRICS]
    stages = "IPM stages" if variant.get("group") else "IPM stage"
    return [[f"LDP, {n} seeds of the {stages} (mean ± std)", *cells, "", "", ""]]


def seeds_section(seeds: dict | None, source: str | None) -> list[str]:
    """Every variant of ``scripts/studies/seeds.py``: validation (and eval) mean ± std over
    seeds."""
    variants = (seeds or {}).get("variants")
    if not variants:
        return []
    header = ["variant", "seeds", "val. hipADE m (IPM)", "val. hipFDE m (IPM)", "val. MPJPE m",
              "val. FSE cm", "eval MPJPE m", "eval hipADE m", "eval hipFDE m",
              "group: val. MPJPE m", "group: eval MPJPE / hipADE / hipFDE m"]  # fmt: skip
    rows = []
    for name, variant in variants.items():
        summary = variant["summary"]
        single = summary.get("single", {})
        ev = summary.get("evaluation", {}).get("single", {})
        val, test = ev.get("validation", {}), ev.get("eval", {})
        group = summary.get("evaluation", {}).get("group", {})
        g_val, g_test = group.get("validation", {}), group.get("eval", {})
        g_eval = (
            " / ".join(_pm(g_test[k]) for k in ("mpjpe", "hip_ade", "hip_fde")) if g_test else "—"
        )
        # The shipped recipe fits the validation carve too (single_fit "all"): its
        # single-person validation numbers would be training numbers, so none are shown.
        fitted = any(s.get("single_fit") == "all" for s in variant["seeds"])
        val_cells = ["fitted", "fitted"] if fitted else [_pm(val.get("mpjpe")), _pm(val.get("fse"))]
        rows.append([f"`{name}`", ", ".join(str(s["seed"]) for s in variant["seeds"]),
                     _pm(single.get("val_hip_ade")), _pm(single.get("val_hip_fde")),
                     *val_cells, _pm(test.get("mpjpe")),
                     _pm(test.get("hip_ade")), _pm(test.get("hip_fde")),
                     _pm(g_val.get("mpjpe")), g_eval])  # fmt: skip
    frozen = (seeds or {}).get("frozen", {}).get("single")
    if frozen:
        val, test = frozen["validation"], frozen["eval"]
        rows.append(["frozen pose (same trials)", "—", _num(val["hip_ade"]), _num(val["hip_fde"]),
                     _num(val["mpjpe"]), _num(val["fse"]), _num(test["mpjpe"]),
                     _num(test["hip_ade"]), _num(test["hip_fde"]), "", ""])  # fmt: skip
    lines = [
        "## Seeds",
        "",
        f"From `{source}`, written by `scripts/studies/seeds.py` (one command per variant, "
        "below). Each "
        "seed retrains the single-person IPM stage and is scored with the restoration of the "
        "model folder named in its command; validation = the trials carved from the training "
        "split (`ldp_core/training/splits.py`), where every choice is made; the eval columns "
        'are reported, never used to choose; "fitted": the variant\'s single-person IPM '
        "trains on the validation trials too (the shipped recipe's fixed stop, chosen by "
        "k-fold), so it has no single-person validation number. Mean ± sample std over the "
        "seeds.",
        "",
        *_table(header, rows),
        "",
    ]
    for name, v in variants.items():
        line = f"* `{name}`: `{v['command']}`"
        if v.get("rescored"):  # scored again, no training: a later restoration or cleanup
            line += f"; scored again with `{v['rescored']['command']}`"
        lines.append(line)
    return [*lines, ""]


def targets_section(results: dict) -> list[str]:
    """The issue's targets (paper's LDP row, FSE within 2× of the ground truth's): met or not."""
    keys = (("MPJPE", "mpjpe", 0), ("hipADE", "hip_ade", 1), ("hipFDE", "hip_fde", 2),
            ("MBLE", "mble", 3))  # fmt: skip
    rows = []
    for scenario in SCENARIOS:
        model = results[scenario].get("model")
        if model is None:
            continue
        m = model["metrics"]
        paper = PAPER_ROWS[scenario][0][1]
        for title, key, i in keys:
            ours, target = m[key], paper[i]
            verdict = "met" if ours <= target + 1e-12 else f"missed by {ours - target:.4f}"
            better = (target - ours) / target if target else 0.0
            rows.append([scenario, title, _num(ours, 4), f"≤ {_num(target)}", verdict,
                         f"{better:+.0%}" if target else "—"])  # fmt: skip
        fse, gt = m["fse"], m["fse_ground_truth"]
        verdict = "met" if fse <= 2 * gt else f"missed ({fse / gt:.0f}× the ground truth)"
        rows.append([scenario, "FSE cm", _num(fse), f"≤ {_num(2 * gt)} (2× GT)", verdict, "—"])
    if not rows:
        return []
    header = ["scenario", "metric", "this project", "target", "verdict", "vs paper"]
    return ["## Targets", "", *_table(header, rows), "",
            "\"vs paper\" is the relative improvement over the paper's LDP row (positive = "
            "better). Aim from the issue: 20 % better than the paper.", ""]  # fmt: skip


def speed_section(bench: dict | None, source: str | None) -> list[str]:
    """Inference speed from ``scripts/bench/benchmark_inference.py --json``, medians."""
    if not bench:
        return []
    rows = []
    for w in bench.get("workloads", []):
        sec = w.get("seconds", {})
        cell = lambda part, sec=sec: _num(sec.get(part, {}).get("per_frame", {}).get("median"), 5)  # noqa: E731
        rows.append([str(w.get("workload")), _num(w.get("people")), _num(w.get("frames")),
                     cell("rollout"), cell("restore"), cell("total")])  # fmt: skip
    machine = bench.get("machine", {})
    return [
        "## Inference speed",
        "",
        f"From `{source}` (written by `scripts/bench/benchmark_inference.py --json`): median "
        "seconds "
        f"per predicted frame over {bench.get('repeats')} runs, numpy + onnxruntime "
        f"{machine.get('onnxruntime')} on {machine.get('cpu')} ({machine.get('cores')} cores, "
        "1 onnxruntime thread). Paper: 0.19 s per frame for 13 people on a GPU.",
        "",
        *_table(["workload", "people", "frames", "IPM rollout", "restoration", "total"], rows),
        f"\nPeak resident memory: {_num(bench.get('peak_memory_mib'), 0)} MiB.",
        "",
    ]


def _summarise(value) -> str:
    """One cell for any JSON value: numbers rounded, long lists summarised."""
    if isinstance(value, dict):
        return ", ".join(f"{k}: {_summarise(v)}" for k, v in list(value.items())[:8]) + (
            ", …" if len(value) > 8 else ""
        )
    if isinstance(value, list):
        if len(value) <= 4:
            return "[" + ", ".join(_summarise(v) for v in value) + "]"
        return f"{len(value)} entries, first {_summarise(value[0])}, last {_summarise(value[-1])}"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _scalar(value) -> bool:
    return value is None or isinstance(value, str | int | float | bool)


WALL_KEYS = ("seconds", "wall_seconds", "wall_time_s", "wall_time", "total_seconds")
#: Bulky entries that are not results (normalisation statistics, model objects, file paths).
BULK_KEYS = ("stats", "models", "paths")


def artist_carried(model_dir: Path | None) -> dict | None:
    """The ``carried_from`` record of the set's artist stage (``train_artist --from-set``),
    or None (no set, no artist stage, or trained with the set)."""
    sidecar = None if model_dir is None else Path(model_dir) / "ipm_artist_self_force.json"
    if sidecar is None or not sidecar.is_file():
        return None
    meta = json.loads(sidecar.read_text()).get("meta", {})
    return ((meta.get("training_config") or {}).get("artist") or {}).get("carried_from")


def training_section(summary: dict | None, source: str | None,
                     carried: dict | None = None) -> list[str]:  # fmt: skip
    """Whatever the training summary holds: wall time, machine, stages, validation numbers;
    ``carried``: the ``carried_from`` record of the set's artist stage, if it was carried."""
    lines = ["## Training", ""]
    if summary is None:
        return lines + ["No training summary given (`--training-log`).", ""]
    if not isinstance(summary, dict):
        return lines + [f"`{source}` does not hold a JSON object; nothing to report.", ""]
    lines += [f"From `{source}`.", ""]
    if carried:
        lines += [
            "The set's artist stage was carried unchanged from another model set (network "
            f"`{str(carried.get('sha256'))[:12]}…`, trained onto a set of run "
            f"`{str(carried.get('run_id'))[:8]}…`; `train_artist --from-set`; its own record is "
            "`training_summary_artist.json` beside the set): the `artist` rows below are this "
            "run's own artist stage, which is not in the set.",
            "",
        ]
    wall = next((summary[k] for k in WALL_KEYS if isinstance(summary.get(k), int | float)), None)
    facts = []
    if wall is not None:
        facts.append(["wall time", f"{wall:.0f} s ({wall / 60:.1f} min)"])
    for key, value in summary.items():
        if key == "stages" or (key in WALL_KEYS and value == wall):
            continue
        facts.append([key, _summarise(value)])
    if facts:
        lines += _table(["", "value"], facts) + [""]
    stages = summary.get("stages")
    if isinstance(stages, dict) and stages:
        dicts = {k: v for k, v in stages.items() if isinstance(v, dict)}
        columns: list[str] = []
        for stage in dicts.values():
            columns += [k for k, v in stage.items() if _scalar(v) and k not in columns]
        columns.sort(key=lambda k: k != "seconds")
        rows = [
            [name, *(_summarise(stage.get(c, "—")) for c in columns)]
            for name, stage in dicts.items()
        ]
        lines += ["Per stage:", "", *_table(["stage", *columns], rows), ""]
        for name, stage in stages.items():
            if not isinstance(stage, dict):
                lines.append(f"* {name}: {_summarise(stage)}")
                continue
            for key, value in stage.items():
                if not _scalar(value) and key not in BULK_KEYS:
                    lines.append(f"* {name} / {key}: {_summarise(value)}")
        lines.append("")
    elif stages is not None:
        lines += [f"Stages: {_summarise(stages)}", ""]
    return lines


FIGURE_INDEX = "index.json"


def find_figures(folder: Path, page_dir: Path) -> dict:
    """The PNG files in ``folder`` as relative links from ``page_dir``, with captions.

    Order and captions come from ``folder/index.json`` (written by ``plot_results.py``)
    where it lists a file; other PNG files follow by name. Returns ``{"items": [{"link",
    "caption"}], "source": index.json without its figure list, or None}``.
    """
    pngs = sorted(folder.glob("*.png")) if folder.is_dir() else []
    if not pngs:
        return {"items": [], "source": None}
    index = None
    try:
        index = json.loads((folder / FIGURE_INDEX).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        pass
    listed = index.get("figures", []) if isinstance(index, dict) else []
    captions = {
        f["file"]: str(f.get("caption", ""))
        for f in listed
        if isinstance(f, dict) and isinstance(f.get("file"), str)
    }
    names = {p.name: p for p in pngs}
    order = [n for n in captions if n in names] + [n for n in names if n not in captions]
    items = [
        {
            "link": Path(os.path.relpath(names[n], page_dir)).as_posix(),
            "caption": captions.get(n) or n,
        }
        for n in order
    ]
    source = {k: v for k, v in index.items() if k != "figures"} if captions else None
    return {"items": items, "source": source}


def figures_section(figures: dict | None) -> list[str]:
    """Markdown image links with captions; nothing when there are no pictures."""
    if not figures or not figures["items"]:
        return []
    lines = ["## Figures", ""]
    source = figures["source"]
    if source:
        lines += [
            f"Drawn by `{source.get('command', 'scripts/reports/plot_results.py')}` with the model "
            f"`{source.get('model', '?')}` at commit {source.get('commit', '?')}.",
            "",
        ]
    else:
        lines += ["Pictures found beside this page (no index.json with captions).", ""]
    for item in figures["items"]:
        alt = item["caption"].split(":", 1)[0][:80].replace("[", "(").replace("]", ")")
        lines += [f"![{alt}]({item['link']})", "", f"*{item['caption']}*", ""]
    return lines


PREDICTOR_NAMES = {
    "model": "LDP (this project)",
    "model_raw": "LDP without foot-contact cleanup",
    "model_25": "LDP, 25 % data (this project)",
    "frozen": "frozen pose (measured)",
}


def render(results: dict, context: dict) -> str:
    """The whole RESULTS.md as text. ``context`` holds provenance and model descriptions."""
    names = PREDICTOR_NAMES
    lines = [
        "# Results",
        "",
        "Generated by `scripts/reports/make_results.py`; do not edit by hand.",
        "",
        f"* date: {context['date']}",
        f"* git commit: {context['commit']}",
        f"* command: `{context['command']}`",
        f"* data: `{context['data_dir']}` (MANIFEST sha256 {context['data_hash']})",
        f"* machine: {context['machine']}",
        f"* model: {context['model']}",
        f"* 25 % model: {context['model_25']}",
        "",
        "Protocol (spec §7): eval split; from frame 0 of every person with zero initial "
        "velocity and the dataset's push rows, predict frames 1 … T−1; metrics pooled over all "
        "person-frames. MPJPE, hipADE, hipFDE, MBLE in m; FSE in cm (toe skating below 2.5 cm, "
        "velocity in cm per frame).",
        "",
        "\\* The paper's FSE threshold and unit are not stated, so the paper's FSE is not "
        "comparable with ours; compare a model's FSE with the ground truth's row.",
        "",
    ]
    for scenario in SCENARIOS:
        lines += scenario_section(scenario, results[scenario], names, context.get("seeds"))
    lines += targets_section(results)
    lines += [
        "## Breakdown by push strength",
        "",
        "Push labels as in the paper; in the group data only wait_2 trials carry one (medium).",
        "",
    ]
    for scenario in SCENARIOS:
        lines += label_section(scenario, results[scenario], names)
    lines += figures_section(context.get("figures"))
    lines += seeds_section(context.get("seeds"), context.get("seeds_source"))
    loso = zip(context.get("loso") or [], context.get("loso_source") or [], strict=True)
    for i, (doc, src) in enumerate(loso):
        lines += loso_section(doc, src, heading=i == 0)
    lines += efficiency_section(results)
    times = [
        [s, names[n], f"{r['seconds']:.2f}", _num(r["metrics"]["person_frames"])]
        for s in SCENARIOS
        for n, r in results[s].items()
    ]
    lines += [
        "## Evaluation time",
        "",
        "Wall time of each evaluation above on the machine named at the top (prediction "
        "and metrics, data already loaded).",
        "",
        *_table(["scenario", "predictor", "seconds", "person-frames"], times),
        "",
    ]
    lines += speed_section(context.get("benchmark"), context.get("benchmark_source"))
    lines += training_section(context.get("training"), context.get("training_source"),
                              context.get("artist_carried"))  # fmt: skip
    return "\n".join(lines).rstrip() + "\n"


# ----------------------------------------------------------------------------- entry point


def results_document(results: dict, context: dict) -> dict:
    """What ``results.json`` holds: provenance and the full-precision evaluation results
    ``{scenario: {predictor: evaluate(...) result + "seconds", "predictor"}}``."""
    keys = ("date", "commit", "command", "data_dir", "data_hash", "model", "model_25")
    return {
        "format_version": 1,
        **{k: context[k] for k in keys},
        "names": dict(PREDICTOR_NAMES),
        "precision": {"tables": 3, "targets": 4},
        "results": results,
        "seeds": context.get("seeds"),
        "loso": context.get("loso"),
    }


def _read_summary(path: str) -> dict:
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise LDPError(f"cannot read the training summary {path}: {exc}") from None


@one_line_errors("make_results")
def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser().parse_args(argv)
    log = lambda message: print(message, file=sys.stderr, flush=True)  # noqa: E731
    data_dir = resolve_data_dir(args.data)
    model_dir, model_text = model_status(args.models)
    model_25_dir, model_25_text = model_status(args.models_25)
    predictors = build_predictors(model_dir, model_25_dir)
    summary = _read_summary(args.training_log) if args.training_log else None
    bench = _read_summary(args.benchmark) if args.benchmark else None
    seeds = _read_summary(args.seeds) if args.seeds else None
    loso = [_read_summary(path) for path in args.loso] if args.loso else None
    results = run_evaluations(data_dir, predictors, log=log)
    context = {
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "commit": git_state(REPO_ROOT),
        "command": script_command(__file__, argv),
        "data_dir": display_path(data_dir),
        "data_hash": data_fingerprint(data_dir),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, {platform.system()}, "
        f"Python {platform.python_version()}",
        "model": model_text,
        "model_25": model_25_text,
        "training": summary,
        "training_source": args.training_log,
        "artist_carried": artist_carried(model_dir),
        "benchmark": bench,
        "benchmark_source": args.benchmark,
        "seeds": seeds,
        "seeds_source": args.seeds,
        "loso": loso,
        "loso_source": args.loso,
    }
    out = Path(args.out)
    figures_dir = Path(args.figures) if args.figures else out.parent / "img"
    context["figures"] = find_figures(figures_dir, out.parent)
    json_path = Path(args.json) if args.json else out.parent / "results.json"
    write_atomic(out, render(results, context), what="the results page")
    document = json.dumps(results_document(results, context), indent=1) + "\n"
    write_atomic(json_path, document, what="the results JSON")
    if args.save_json:
        for scenario, evals in results.items():
            for name, result in evals.items():
                target = Path(args.save_json) / f"{name}_{scenario}.json"
                payload = {**result, "data_dir": context["data_dir"]}
                write_atomic(target, json.dumps(payload, indent=2), what="results")
    log(f"wrote {out} and {json_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
