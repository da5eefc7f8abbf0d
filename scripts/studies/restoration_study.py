"""Restoration designs over several seeds, scored the way the model is used (validation only).

    # one run per variant and seed (runs can go in parallel, one core each):
    .venv/bin/python scripts/studies/restoration_study.py train --data ../shared/data/fzj_push \
        --models models/ --variant both --seed 0
    # the shipped restoration is "recorded" seed 0 (checked against its sidecars):
    .venv/bin/python scripts/studies/restoration_study.py train --data ../shared/data/fzj_push \
        --models models/ --variant recorded --seed 0 --existing models/
    # score every finished run again with the current code (e.g. after a cleanup change):
    .venv/bin/python scripts/studies/restoration_study.py rescore --data ../shared/data/fzj_push
    # collect every finished run into docs/restoration_study.json and docs/restoration.md:
    .venv/bin/python scripts/studies/restoration_study.py report

``train`` trains the four restoration networks (``ldp_core.training.train_restoration``)
with the settings of ``--variant`` and ``--seed`` on the fit trials of ``carve_validation``
(both scenarios, as ``ldp train`` does), into ``<runs>/<variant>/seed_<k>/``
(git-ignored), without the wall-clock guard (so a busy machine cannot change the result).
Variants that train on IPM rollouts get them from the IPM networks of ``--models`` (the
shipped physics, trained on the same fit trials). Each run is then scored on the
validation trials: (a) restoration driven by the recorded IPM (``validation`` of the
training report) and (b) the whole prediction (the IPM of ``--models`` + these
restoration networks), per scenario, with and without the foot-contact cleanup. The eval
split is never read.

``report`` writes ``--json`` (every run, and mean ± sample std per variant) and replaces
the block between the ``restoration-study`` markers of ``--doc`` with the table.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import shutil
import statistics
import sys
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from ldp_core.data import add_data_argument, load_trials, resolve_data_dir
from ldp_core.evaluate import FrozenPredictor, ReplayPredictor, evaluate, prediction_positions
from ldp_core.fileio import write_atomic
from ldp_core.metrics import around_hip_errors
from ldp_core.provenance import git_state, script_command
from ldp_core.runtime.foot_contact import FootContactConfig, clean_foot_contacts
from ldp_core.runtime.model_files import read_sidecar, with_sidecars
from ldp_core.runtime.predictor import load_predictor
from ldp_core.runtime.restoration import MODEL_FILES, Restorer
from ldp_core.training.splits import carve_validation
from ldp_core.training.train_restoration import RestorationConfig, train_restoration

REPO_ROOT = Path(__file__).resolve().parents[2]

SCENARIOS = ("single", "group")
#: Settings applied on top of ``RestorationConfig()``. "both" doubles the sequences of an
#: epoch, so it runs half the epochs: the same number of gradient steps and about the
#: same time as "recorded".
VARIANTS = {
    "recorded": {"ipm_source": "recorded", "cvae_epochs": 20, "sampler_epochs": 30},
    "both": {"ipm_source": "both", "cvae_epochs": 10, "sampler_epochs": 15},
    "rollouts": {"ipm_source": "rollouts", "cvae_epochs": 20, "sampler_epochs": 30},
}
BEGIN, END = "<!-- restoration-study:begin -->", "<!-- restoration-study:end -->"


def _around_hip_error(trials, predictions) -> float:
    """Mean error (m) of the joints around the hip over the predicted person-frames."""
    errs = [around_hip_errors(prediction_positions(t, predictions[t.name]), t.positions)
            for t in trials]  # fmt: skip
    return float(np.concatenate(errs).mean())


def score(predictor, trials_by_scenario: dict) -> dict:
    """Validation metrics of the whole prediction per scenario, cleanup off and on, and
    ``<scenario>_body``: the error of the uncleaned body around the hip (m)."""
    out = {}
    for scenario, trials in trials_by_scenario.items():
        cached = {t.name: predictor.predict(t) for t in trials}
        out[f"{scenario}_body"] = {"mpjpe": _around_hip_error(trials, cached)}
        frozen = {t.name: FrozenPredictor().predict(t) for t in trials}
        out[f"{scenario}_body_frozen"] = {"mpjpe": _around_hip_error(trials, frozen)}
        for clean in (False, True):
            replay = ReplayPredictor(cached, clean_foot_contacts if clean else None)
            m = evaluate(trials, replay)["metrics"]
            out[f"{scenario}_{'clean' if clean else 'raw'}"] = {
                k: m[k] for k in ("mpjpe", "hip_ade", "hip_fde", "fse", "fse_ground_truth")
            }
    return out


def register_existing(args, config, predictor, split) -> int:
    """Record an already trained restoration (e.g. the shipped one) as this variant and
    seed, after checking that its sidecars say it was trained with exactly ``config``
    (the wall-clock guard and threads aside: a guard that never acted changes nothing)."""
    source = Path(args.existing)
    meta = read_sidecar(source / MODEL_FILES["lower_decoder"])["meta"]
    trained = {"ipm_source": "recorded", **meta["config"]}
    wanted = asdict(config)
    differ = {k: (trained.get(k), v) for k, v in wanted.items()
              if k not in ("time_budget_s", "threads") and trained.get(k) != v}  # fmt: skip
    if differ:
        print(f"restoration_study: error: {source} was not trained as {args.variant} seed "
              f"{args.seed}: {differ}", file=sys.stderr)  # fmt: skip
        return 2
    out_dir = _run_dir(args)
    for file in with_sidecars(MODEL_FILES.values()):
        shutil.copyfile(source / file, out_dir / file)
    write_result(args, config, predictor, split, out_dir, existing=str(source),
                 train_seconds=None, best_epochs=None, recorded_ipm=meta["validation"])  # fmt: skip
    print(f"[study] registered {source} as {args.variant} seed {args.seed}")
    return 0


def _run_dir(args) -> Path:
    out_dir = Path(args.runs) / args.variant / f"seed_{args.seed}"
    out_dir.mkdir(parents=True, exist_ok=True)
    return out_dir


def write_result(args, config, predictor, split, out_dir: Path, **specific) -> dict:
    """Score the restoration networks in ``out_dir`` (with the IPM of ``predictor``) on the
    validation trials and write ``out_dir/result.json``: the run's settings and command,
    the scores and ``specific`` (how the networks came to be)."""
    predictor.restorer = Restorer.load(out_dir)
    result = {
        "variant": args.variant,
        "seed": args.seed,
        "settings": VARIANTS[args.variant],
        "config": asdict(config),
        "ipm_from": str(args.models),
        "ipm_note": args.ipm_note,
        "command": script_command(__file__, sys.argv[1:]),
        "git_commit": git_state(REPO_ROOT),
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        **specific,
        "prediction": score(predictor, {s: split[s][1] for s in SCENARIOS}),
        "foot_contact": asdict(FootContactConfig()),
    }
    write_atomic(out_dir / "result.json", json.dumps(result, indent=2, default=str) + "\n")
    return result


def rescore(args) -> int:
    """Score every finished run again with the current code (e.g. a changed cleanup)."""
    data = resolve_data_dir(args.data)
    trials = {s: carve_validation(load_trials(data, s, "train"))[1] for s in SCENARIOS}
    for path in sorted(Path(args.runs).glob("*/seed_*/result.json")):
        result = json.loads(path.read_text(encoding="utf-8"))
        predictor = load_predictor(result["ipm_from"], foot_contact=False, restoration=path.parent)
        result["prediction"] = score(predictor, trials)
        result["foot_contact"] = asdict(FootContactConfig())
        result["scored_at"] = git_state(REPO_ROOT)
        write_atomic(path, json.dumps(result, indent=2, default=str) + "\n")
        print(f"[study] rescored {path.parent}", flush=True)
    return 0


def train(args) -> int:
    data = resolve_data_dir(args.data)
    split = {s: carve_validation(load_trials(data, s, "train")) for s in SCENARIOS}
    fit = split["single"][0] + split["group"][0]
    val = split["single"][1] + split["group"][1]
    settings = VARIANTS[args.variant]
    if args.smoke:  # tiny networks, a few steps: checks the command, not the design
        base, settings = (
            RestorationConfig.smoke(),
            {"ipm_source": settings.get("ipm_source", "recorded")},
        )
    else:
        base = RestorationConfig()
    config = replace(base, **settings, seed=args.seed, time_budget_s=None,
                     threads=args.threads)  # fmt: skip
    predictor = load_predictor(args.models, foot_contact=False)
    if args.existing:
        return register_existing(args, config, predictor, split)
    rollouts = None
    if config.ipm_source != "recorded":  # (q, rod) of every fit and validation trial
        rollouts = {t.name: predictor.rollout_trial(t)[:2] for t in fit + val}
    out_dir = _run_dir(args)
    log_file = (out_dir / "train.log").open("w", encoding="utf-8")

    def log(line):
        print(line, flush=True)
        log_file.write(line + "\n")
        log_file.flush()

    summary = train_restoration(fit, val, config, out_dir, log=log, data_dir=data,
                                rollouts=rollouts)  # fmt: skip
    result = write_result(
        args, config, predictor, split, out_dir, train_seconds=summary["seconds"],
        best_epochs={k: v["best_epoch"] for k, v in summary["stages"].items()},
        recorded_ipm=summary["validation"],
    )  # fmt: skip
    scores = [f"{k} MPJPE {v['mpjpe'] * 100:.2f} cm" for k, v in result["prediction"].items()]
    log(f"[study] {args.variant} seed {args.seed}: " + ", ".join(scores))
    return 0


def _note(result: dict) -> str:
    return f", {result['ipm_note']}" if result.get("ipm_note") else ""


def _origin(result: dict) -> str:
    if result.get("existing"):
        return f"the restoration of `{result['existing']}`"
    return f"{result['train_seconds'] / 60:.1f} min"


def _mean_std(values: list[float]) -> dict:
    return {"mean": statistics.fmean(values),
            "std": statistics.stdev(values) if len(values) > 1 else 0.0}  # fmt: skip


def _columns():
    return [
        ("val. MPJPE single (cleanup)", lambda r: r["prediction"]["single_clean"]["mpjpe"]),
        ("val. MPJPE group (cleanup)", lambda r: r["prediction"]["group_clean"]["mpjpe"]),
        ("val. MPJPE single (raw)", lambda r: r["prediction"]["single_raw"]["mpjpe"]),
        ("val. MPJPE group (raw)", lambda r: r["prediction"]["group_raw"]["mpjpe"]),
        (
            "val. body around the hip, single (raw)",
            lambda r: r["prediction"]["single_body"]["mpjpe"],
        ),
        ("val. body around the hip, group (raw)", lambda r: r["prediction"]["group_body"]["mpjpe"]),
        ("val. FSE single / group (cleanup)", None),
        ("recorded IPM: all / lower / upper", None),
    ]


def report(args) -> int:
    runs = sorted(Path(args.runs).glob("*/seed_*/result.json"))
    if not runs:
        print(f"restoration_study: error: no result.json under {args.runs}", file=sys.stderr)
        return 2
    results = [json.loads(p.read_text(encoding="utf-8")) for p in runs]
    by_variant: dict[str, list[dict]] = {}
    for r in results:
        by_variant.setdefault(r["variant"], []).append(r)
    cm = lambda v: f"{v['mean'] * 100:.2f} ± {v['std'] * 100:.2f}"  # noqa: E731
    summary, rows = {}, []
    for variant in [v for v in VARIANTS if v in by_variant]:
        rs = sorted(by_variant[variant], key=lambda r: r["seed"])
        stats = {name: _mean_std([f(r) for r in rs]) for name, f in _columns() if f}
        fse = [_mean_std([r["prediction"][f"{s}_clean"]["fse"] for r in rs]) for s in SCENARIOS]
        gt = [_mean_std([r["recorded_ipm"][f"mpjpe_{p}"] for r in rs])
              for p in ("all", "lower", "upper")]  # fmt: skip
        summary[variant] = {"seeds": [r["seed"] for r in rs], **stats,
                            "fse_single": fse[0], "fse_group": fse[1],
                            "recorded_ipm_all": gt[0], "recorded_ipm_lower": gt[1],
                            "recorded_ipm_upper": gt[2]}  # fmt: skip
        settings = ", ".join(f"{k}={v}" for k, v in VARIANTS[variant].items()) or "shipped"
        cells = [f"`{variant}` ({settings})", ", ".join(str(r["seed"]) for r in rs)]
        cells += [cm(stats[name]) for name, f in _columns() if f]
        cells.append(f"{fse[0]['mean']:.3f} / {fse[1]['mean']:.3f}")
        cells.append(" / ".join(f"{g['mean'] * 100:.2f}" for g in gt))
        rows.append("| " + " | ".join(cells) + " |")
        for r in rs:
            p = r["prediction"]
            rows.append(
                f"| ↳ seed {r['seed']} ({_origin(r)}) | | "
                f"{p['single_clean']['mpjpe'] * 100:.2f} | {p['group_clean']['mpjpe'] * 100:.2f} | "
                f"{p['single_raw']['mpjpe'] * 100:.2f} | {p['group_raw']['mpjpe'] * 100:.2f} | "
                f"{p['single_body']['mpjpe'] * 100:.2f} | {p['group_body']['mpjpe'] * 100:.2f} | "
                f"{p['single_clean']['fse']:.3f} / {p['group_clean']['fse']:.3f} | "
                + " / ".join(f"{r['recorded_ipm'][f'mpjpe_{k}'] * 100:.2f}"
                             for k in ("all", "lower", "upper")) + " |"
            )  # fmt: skip
    doc = {
        "command": script_command(__file__, sys.argv[1:]),
        "variants": VARIANTS,
        "summary": summary,
        "runs": results,
    }
    write_atomic(Path(args.json), json.dumps(doc, indent=2) + "\n")
    rank = {v: (d["val. MPJPE single (cleanup)"]["mean"] + d["val. MPJPE group (cleanup)"]["mean"])
            / 2 for v, d in summary.items()}  # fmt: skip
    fse_gt = {s: results[0]["prediction"][f"{s}_clean"]["fse_ground_truth"] for s in SCENARIOS}
    allowed = [v for v, d in summary.items()
               if all(d[f"fse_{s}"]["mean"] <= 2 * fse_gt[s] for s in SCENARIOS)]  # fmt: skip
    chosen = min(allowed, key=rank.get) if allowed else None
    doc["chosen"] = chosen
    write_atomic(Path(args.json), json.dumps(doc, indent=2) + "\n")
    verdict = (f"Rule: the lowest mean over the seeds of (single + group) / 2 validation MPJPE "
               f"with the cleanup, among variants whose mean FSE is within 2× the ground "
               f"truth's in both scenarios: **`{chosen}`** ("
               + ", ".join(f"`{v}` {rank[v] * 100:.2f} cm" for v in rank) + ").")  # fmt: skip
    head = ["variant", "seeds"] + [name for name, _ in _columns()]
    hip = {s: results[0]["prediction"][f"{s}_clean"]["hip_ade"] for s in SCENARIOS}
    block = "\n".join([
        BEGIN,
        f"Generated by `{script_command(__file__, ['report'])}` from `{args.json}`; "
        "the train commands are in each run's `command`. Validation trials only (20 trials, "
        "63 people); MPJPE in cm, mean ± sample std over the seeds. Whole prediction = "
        f"the IPM of `{results[0]['ipm_from']}`{_note(results[0])} (validation hipADE "
        f"{hip['single'] * 100:.2f} "
        f"cm single, {hip['group'] * 100:.2f} cm group, the same in every run) + the run's "
        "restoration; FSE in cm (ground truth: "
        f"{results[0]['prediction']['single_clean']['fse_ground_truth']:.3f} / "
        f"{results[0]['prediction']['group_clean']['fse_ground_truth']:.3f}). "
        "\"Body around the hip\": the error of the joints relative to the hip, which the "
        "restoration alone decides (the first pose's body held still around the hip: "
        f"{results[0]['prediction']['single_body_frozen']['mpjpe'] * 100:.2f} cm single, "
        f"{results[0]['prediction']['group_body_frozen']['mpjpe'] * 100:.2f} cm group). "
        "\"Recorded IPM\": restoration alone, driven by the recorded pendulums (all joints / "
        "lower / upper body).",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
        *rows,
        "",
        verdict,
        END,
    ])  # fmt: skip
    doc_path = Path(args.doc)
    text = doc_path.read_text(encoding="utf-8") if doc_path.is_file() else ""
    if BEGIN in text and END in text:
        text = text[: text.index(BEGIN)] + block + text[text.index(END) + len(END) :]
    else:
        text = text.rstrip("\n") + "\n\n## Restoration designs over seeds\n\n" + block + "\n"
    write_atomic(doc_path, text)
    print(block)
    return 0


RUNS_HELP = "folder of the runs (default: %(default)s)"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="restoration_study.py",
                                     description=__doc__.split("\n\n")[0])  # fmt: skip
    sub = parser.add_subparsers(dest="command", required=True, help="what to do")
    t = sub.add_parser("train", help="train and score one variant and seed")
    add_data_argument(t)
    t.add_argument(
        "--models", default="models/", help="model set whose IPM is used (default: %(default)s)"
    )
    t.add_argument(
        "--variant", choices=sorted(VARIANTS), required=True, help="restoration variant to train"
    )
    t.add_argument("--seed", type=int, default=0, help="training seed (default: %(default)s)")
    t.add_argument(
        "--threads", type=int, default=1, help="torch CPU threads (default: %(default)s)"
    )
    t.add_argument("--runs", default="runs/restoration_study", help=RUNS_HELP)
    t.add_argument("--smoke", action="store_true", help="tiny config (tests)")
    t.add_argument("--ipm-note", help="where the IPM of --models comes from (for the report)")
    t.add_argument("--existing", help="no training: record the restoration of this model "
                   "folder (its sidecars must show this variant's settings and seed)")  # fmt: skip
    c = sub.add_parser("rescore", help="score every finished run again with the current code")
    add_data_argument(c)
    c.add_argument("--runs", default="runs/restoration_study", help=RUNS_HELP)
    r = sub.add_parser("report", help="collect the finished runs")
    r.add_argument("--runs", default="runs/restoration_study", help=RUNS_HELP)
    r.add_argument(
        "--json",
        default="docs/restoration_study.json",
        help="JSON of all runs (default: %(default)s)",
    )
    r.add_argument(
        "--doc",
        default="docs/restoration.md",
        help="page whose table is rewritten (default: %(default)s)",
    )
    args = parser.parse_args(argv)
    return {"train": train, "rescore": rescore, "report": report}[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
