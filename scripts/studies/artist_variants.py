"""Artist-stage variants: train one onto a copy of a model set, then compare their realism
reports (validation trials only; never the eval split).

    # train a variant (ArtistTrainConfig options as JSON) onto a copy of models/
    python scripts/studies/artist_variants.py train --data ../shared/data/fzj_push \\
        --out runs/artist/mu50 --options '{"friction_init": 50, "checkpoint_travel_weight": 1}'
    # its realism report on the validation trials (the shipped set's command, --model DIR)
    python scripts/reports/realism_report.py --model runs/artist/mu50 --no-figures \\
        --out runs/artist/mu50.md --json runs/artist/mu50.json
    # the shipped stage with its presets scaled (a recalibration without retraining)
    python scripts/studies/artist_variants.py presets --out runs/artist/x1.15 --scale 1.15
    # the table of every variant, with the selection rule applied
    python scripts/studies/artist_variants.py summarise --json docs/artist_variants.json \\
        shipped=docs/realism.json mu50=runs/artist/mu50.json ...
    # a later round: the earlier rows kept, the new reports added
    python scripts/studies/artist_variants.py summarise --keep docs/artist_variants.json \\
        --json docs/artist_variants.json pK28=runs/artist/pK28.json ...

``train`` copies the model set (without ``fraction_25``), trains
``ArtistTrainConfig(**options)`` (``"physics": {...}`` switches of ``PhysicsConfig`` over
``ARTIST_PHYSICS``, e.g. ``{"push_input": true}``) on the carve's single-person fit trials
(``train_artist.add_to_model_set``), and writes ``variant.json`` (the options, the best
validation score and iteration, the presets and μ) next to the set's files, with the stage's
own ``training_log_artist.txt`` and ``training_summary_artist.json`` in place of the copied
set's. ``presets`` copies a set with its artist presets (``presets_N``, in the
stage's sidecar and the manifest) times ``--scale`` and ``variant.json`` recording the scale.
``summarise``
reads realism reports (``realism_report.py --json``) and, where a ``variant.json`` sits
beside the report's model folder, the training record, and prints one Markdown row per
variant. The rule (``RULE``) is the one fixed before the first variant's report was read.
Rows whose options differ only in ``seed`` are also summed up as one recipe (mean ± std
over the seeds, gates passed), beside the rule, not part of it.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from ldp_core.fileio import write_atomic
from ldp_core.provenance import script_command

GATE_TESTS = "tests/core/test_plausibility.py tests/core/test_artist_dynamics.py"
RULE = (
    "the most passed targets of the validation report (main table, 6 s shots, side pushes, "
    "continuity, the line); ties: the lower artist single + group MPJPE; the chosen variant "
    f"ships only if it also passes {GATE_TESTS} (their non-xfail tests)"
)


def train(args) -> int:
    from dataclasses import replace

    import torch

    from ldp_core.training.train_artist import ARTIST_PHYSICS, ArtistTrainConfig, add_to_model_set

    options = json.loads(args.options)
    settings = dict(options)
    if "physics" in settings:  # switches of PhysicsConfig over the artist physics
        settings["physics"] = replace(ARTIST_PHYSICS, **settings["physics"])
    out = Path(args.out)
    if out.exists():
        raise SystemExit(f"{out} exists; give a new folder")
    shutil.copytree(args.models, out, ignore=shutil.ignore_patterns("fraction_25"))
    torch.set_num_threads(args.threads)
    lines: list[str] = []

    def log(message: str) -> None:
        print(message, flush=True)
        lines.append(message)

    history = add_to_model_set(args.data, out, ArtistTrainConfig(**settings), log=log)
    # the stage's own record, replacing the copied set's (as a shipped set has it)
    write_atomic(out / "training_log_artist.txt", "\n".join(lines) + "\n")
    write_atomic(out / "training_summary_artist.json", json.dumps(history, indent=1) + "\n")
    record = {"options": options, "best_iteration": history["best_iteration"],
              "best": history["best"], "presets_N": history["presets_N"],
              "friction_mu": history["friction_mu"], "seconds": history["seconds"]}  # fmt: skip
    write_atomic(out / "variant.json", json.dumps(record, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


def presets(args) -> int:
    from ldp_core.models_cli import previous_settings
    from ldp_core.runtime.model_set import read_model_set, write_manifest

    if not args.scale > 0:
        raise SystemExit(f"--scale must be > 0, got {args.scale}")
    out = Path(args.out)
    if out.exists():
        raise SystemExit(f"{out} exists; give a new folder")
    prefix = read_model_set(args.models)["ipm"]["artist"]["prefix"]  # checks the set first
    tmp = out.with_name(out.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(args.models, tmp, ignore=shutil.ignore_patterns("fraction_25"))
    sidecar = tmp / f"{prefix}_self_force.json"
    meta = json.loads(sidecar.read_text())
    scaled = {k: round(v * args.scale, 3) for k, v in meta["meta"]["presets_N"].items()}
    meta["meta"]["presets_N"] = scaled
    write_atomic(sidecar, json.dumps(meta, indent=1) + "\n")
    settings = previous_settings(tmp)
    write_manifest(tmp, settings)  # the presets from the sidecar
    record = {"options": {"presets_scale": args.scale}, "best_iteration": None, "best": None,
              "presets_N": scaled, "friction_mu": settings["artist"]["friction_mu"]}  # fmt: skip
    write_atomic(tmp / "variant.json", json.dumps(record, indent=1) + "\n")
    read_model_set(tmp)
    tmp.rename(out)
    print(f"wrote {out}: presets N {scaled}")
    return 0


def _row(rows: list[dict], name: str) -> dict:
    return next(r for r in rows if r["row"] == name)


def summarise_one(label: str, report: dict) -> dict:
    """The numbers of one realism report that the variants are compared on."""
    rows = report["rows"]
    extras = report["extras"]
    continuity = extras["continuity"]
    others = continuity["other_scenes"]
    side = extras["side_pushes"]
    shots = extras["long_shots"]["summary"]
    line = continuity["line"]
    checks = [r["pass"] for r in rows if r.get("pass") is not None]
    checks += [shots["at_rest_in_time"] == shots["scenes"], shots["natural"] == shots["people"]]
    checks += [all(v["hops"] == 0 and v["crossed_people"] == 0 and v["under_floor_people"] == 0
                   for v in side.values())]  # fmt: skip
    checks += [continuity["max_change_m"] <= 0.01, line["pushed_share"] >= 0.8]
    out = {
        "label": label,
        "model_id": report["model_id"],
        "passed": int(sum(bool(c) for c in checks)),
        "checks": len(checks),
        "failed": [r["row"] for r in rows if r.get("pass") is False],
        "single_mpjpe": float(
            _row(rows, "single MPJPE / hipADE (m)")["values"]["artist"].split(" / ")[0]
        ),  # fmt: skip
        "group_mpjpe": float(
            _row(rows, "group MPJPE / hipADE (m)")["values"]["artist"].split(" / ")[0]
        ),  # fmt: skip
    }
    travel_rows = (
        ("travel", "single hip travel at the recording's end, mean (m)"),
        ("travel_025", "single hip travel 0.25 s after the onset, mean (m)"),
    )
    for key, name in travel_rows:
        v = _row(rows, name)["values"]
        out[key] = {"artist": float(v["artist"]), "recording": float(v["recording"])}
    out["pushed_ge_08"] = _row(rows, "group: pushed person travels ≥ 0.8× anybody else")[
        "values"]["artist"]  # fmt: skip
    out["line5_travel_m"] = line["travel_m"]
    out["line5_pushed_share"] = line["pushed_share"]
    out["continuity_line5_cm"] = 100 * continuity["max_change_m"]
    out["continuity_other_cm"] = 100 * max(
        c["max_change_m"] for scene in others.values() for c in scene.values()
    )
    out["side_hops"] = sum(v["hops"] for v in side.values())
    out["builtin_strong_travel_m"] = extras["bystanders"]["pushed_travel_m"]
    model_dir = Path(report["model_dir"])
    variant = model_dir / "variant.json"
    if variant.is_file():
        record = json.loads(variant.read_text())
        out.update(options=record["options"], best_iteration=record["best_iteration"],
                   presets_N=record["presets_N"], friction_mu=record["friction_mu"])  # fmt: skip
    return out


def gate_result(log_text: str) -> dict:
    """The gate of the rule from a pytest log of ``GATE_TESTS`` run on a variant's set:
    ``{"passed": bool, "failed": [test ids], "better": [test ids]}``. A strict xfail that
    passes (the variant does better than the shipped set's known miss) is reported by
    pytest as failed; it is listed under ``better`` and does not fail the gate."""
    import re

    failed = re.findall(r"^FAILED (.+?)(?: - .*)?$", log_text, re.M)
    heads = list(re.finditer(r"^_{2,} (.+?) _{2,}$", log_text, re.M))
    better = set()
    for k, head in enumerate(heads):
        end = heads[k + 1].start() if k + 1 < len(heads) else len(log_text)
        if "[XPASS(strict)]" in log_text[head.end() : end]:
            better.add(head.group(1))
    real = [f for f in failed if f.split("::")[-1] not in better]
    return {"passed": bool(re.search(r"\d+ passed", log_text)) and not real, "failed": real,
            "better": sorted(f for f in failed if f not in real)}  # fmt: skip


def markdown(rows: list[dict]) -> str:
    lines = [
        "| variant | options | passed | single / group MPJPE m | single travel m (rec.) | "
        "0.25 s m (rec.) | pushed ≥ 0.8× | line5 travels m | continuity cm, line5 / others | "
        "side-push hops | built-in strong push m | gate |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        opts = ", ".join(_option(k, v) for k, v in r.get("options", {}).items()) or "–"
        mark = " (chosen)" if r.get("chosen") else ""
        lines.append(
            f"| {r['label']}{mark} | {opts} | {r['passed']} / {r['checks']} | "
            f"{r['single_mpjpe']:.3f} / {r['group_mpjpe']:.3f} | "
            f"{r['travel']['artist']:.3f} ({r['travel']['recording']:.3f}) | "
            f"{r['travel_025']['artist']:.3f} ({r['travel_025']['recording']:.3f}) | "
            f"{r['pushed_ge_08']} | {', '.join(f'{t:.2f}' for t in r['line5_travel_m'])} | "
            f"{r['continuity_line5_cm']:.2f} / {r['continuity_other_cm']:.1f} | "
            f"{r['side_hops']} | {r['builtin_strong_travel_m']:.2f} | {_gate_cell(r)} |"
        )
    return "\n".join(lines)


def recipes(rows: list[dict]) -> list[dict]:
    """Rows that differ only in ``seed`` grouped as one recipe (those with ≥ 2 seeds):
    ``{"labels", "seeds", "passed", "single_mpjpe", "group_mpjpe": (mean, sample std),
    "gates": "k / n"}``, in the order of their first row."""
    import statistics

    groups: dict[str, list[dict]] = {}
    for r in rows:
        if "options" not in r:
            continue
        options = {k: v for k, v in r["options"].items() if k != "seed"}
        groups.setdefault(json.dumps(options, sort_keys=True), []).append(r)
    out = []
    for members in groups.values():
        if len(members) < 2:
            continue

        def stat(key, members=members):
            values = [float(m[key]) for m in members]
            return statistics.mean(values), statistics.stdev(values)

        gated = [m for m in members if "gate" in m]
        out.append({
            "labels": [m["label"] for m in members],
            "seeds": [m["options"].get("seed", 0) for m in members],
            "passed": stat("passed"), "single_mpjpe": stat("single_mpjpe"),
            "group_mpjpe": stat("group_mpjpe"),
            "gates": f"{sum(m['gate']['passed'] for m in gated)} / {len(gated)}",
        })  # fmt: skip
    return out


def recipes_markdown(groups: list[dict]) -> str:
    lines = ["| recipe (rows) | seeds | passed, mean ± std | single MPJPE m | group MPJPE m | "
             "gates passed |", "|---|---|---|---|---|---|"]  # fmt: skip
    for g in groups:
        cells = [f"{m:.{d}f} ± {s:.{d}f}" for (m, s), d in
                 ((g["passed"], 1), (g["single_mpjpe"], 3), (g["group_mpjpe"], 3))]  # fmt: skip
        lines.append(f"| {', '.join(g['labels'])} | {', '.join(map(str, g['seeds']))} | "
                     f"{' | '.join(cells)} | {g['gates']} |")  # fmt: skip
    return "\n".join(lines)


def _option(key: str, value) -> str:
    """One option as the table shows it; a geometric sweep 3·1.5^k N·s written as such."""
    if key == "sweep_impulses" and len(value) > 2:
        ratio = value[1] / value[0]
        if all(abs(v - value[0] * ratio**k) < 1e-3 * v for k, v in enumerate(value)):
            return f"{key} {value[0]:g}·{ratio:g}^k N·s, k ≤ {len(value) - 1}"
    return f"{key} {value}"


def _gate_cell(row: dict) -> str:
    gate = row.get("gate")
    if gate is None:
        return "–"

    def short(ids):  # test names without their file, parametrised ones counted
        names = [i.split("::")[-1].split("[")[0] for i in ids]
        return ", ".join(n + (f" ×{names.count(n)}" if names.count(n) > 1 else "")
                         for n in dict.fromkeys(names))  # fmt: skip

    text = "pass" if gate["passed"] else f"fail: {short(gate['failed'])}"
    return text + (f"; passes the strict xfails {short(gate['better'])}" if gate["better"] else "")


def summarise(args) -> int:
    gates = {}
    for item in args.gate or []:
        label, _, path = item.partition("=")
        if not path:
            raise SystemExit(f"give LABEL=PYTEST.log, got {item!r}")
        gates[label] = gate_result(Path(path).read_text())
    rows, earlier = [], None
    if args.keep:  # the rows of an earlier summary (their reports need not be on disk)
        earlier = json.loads(Path(args.keep).read_text())
        new_labels = {item.partition("=")[0] for item in args.reports}
        rows = [r for r in earlier["rows"] if r["label"] not in new_labels]
    for item in args.reports:
        label, _, path = item.partition("=")
        if not path:
            raise SystemExit(f"give LABEL=REPORT.json, got {item!r}")
        report = json.loads(Path(path).read_text())
        if report.get("split") != "validation":
            raise SystemExit(f"{path}: split {report.get('split')!r}; variants are compared "
                             "on validation only")  # fmt: skip
        rows.append(summarise_one(label, report))
        if label in gates:
            rows[-1]["gate"] = gates[label]
    # with gate logs given, only variants whose log passed are candidates
    gated = bool(gates) or any("gate" in r for r in rows)
    candidates = [r for r in rows if r.get("gate", {}).get("passed")] if gated else rows
    if not candidates:
        raise SystemExit("no variant passed the gate")
    best = min(candidates, key=lambda r: (-r["passed"], r["single_mpjpe"] + r["group_mpjpe"]))
    for r in rows:
        r["chosen"] = r is best
    print(markdown(rows))
    print(f"\nchosen ({RULE}): {best['label']}")
    groups = recipes(rows)
    if groups:  # the same options over several seeds (reported, not part of the rule)
        print("\nRecipes over seeds (rows whose options differ only in seed):\n")
        print(recipes_markdown(groups))
    if args.json:
        command = script_command(__file__, sys.argv[1:])
        record = {"command": command, "rule": RULE, "rows": rows}
        if earlier is not None:  # where the kept rows came from, back to the first run
            record["kept_from"] = [earlier["command"], *earlier.get("kept_from", [])]
        write_atomic(Path(args.json), json.dumps(record, indent=1) + "\n")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train a variant onto a copy of a model set")
    t.add_argument("--data", default=None, help="FZJ Push folder (default: LDP_DATA)")
    t.add_argument("--models", default="models/", help="set to copy (default: %(default)s)")
    t.add_argument("--out", required=True, help="new folder for the variant's set")
    t.add_argument(
        "--options", default="{}", help="ArtistTrainConfig options as JSON (default: %(default)s)"
    )
    t.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    r = sub.add_parser("presets", help="copy a set with its artist presets scaled")
    r.add_argument("--models", default="models/", help="set to copy (default: %(default)s)")
    r.add_argument("--out", required=True, help="new folder for the variant's set")
    r.add_argument("--scale", type=float, required=True, help="factor on every preset")
    s = sub.add_parser("summarise", help="compare the variants' realism reports")
    s.add_argument("reports", nargs="+", help="LABEL=REPORT.json (realism_report.py --json)")
    s.add_argument("--json", help="write the rows to this file")
    s.add_argument("--keep", metavar="SUMMARY.json",
                   help="start from the rows of an earlier summary (--json output); a report "
                   "given again under the same label replaces its row")  # fmt: skip
    s.add_argument("--gate", action="append", metavar="LABEL=PYTEST.log",
                   help=f"a pytest log of {GATE_TESTS} run on that variant's set; with any "
                   "given, only variants whose log passed can be chosen")  # fmt: skip
    args = parser.parse_args(argv)
    return {"train": train, "presets": presets, "summarise": summarise}[args.command](args)


if __name__ == "__main__":
    raise SystemExit(main())
