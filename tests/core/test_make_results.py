"""scripts/reports/make_results.py: the RESULTS.md page from in-process evaluations (frozen
only)."""

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from ldp_core.provenance import display_path

from ._synthetic import load_script

REPO_ROOT = Path(__file__).resolve().parents[2]
SCRIPT = REPO_ROOT / "scripts" / "reports" / "make_results.py"


@pytest.fixture(scope="module")
def make_results():
    return load_script("reports/make_results")


def _row(text: str, section: str, label: str) -> list[str]:
    """Cells of the table row starting with ``label`` inside the section ``## section``."""
    body = text.split(f"## {section}\n", 1)[1].split("\n## ", 1)[0]
    for line in body.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] == label:
            return cells[1:]
    raise AssertionError(f"no row {label!r} in section {section!r}")


SUMMARY = {
    "seconds": 125.0,
    "machine": "test machine",
    "stages": {
        "ipm_single": {"seconds": 60.0, "best_val_hip": 0.1234, "val_hip": [[0, 0.3]] * 9},
        "odd": [1, 2],
    },
}


@pytest.mark.data
def test_frozen_only_page(make_results, data_dir, tmp_path, capsys):
    summary = tmp_path / "training_summary.json"
    summary.write_text(json.dumps(SUMMARY))
    out = tmp_path / "docs" / "RESULTS.md"
    argv = ["--data", str(data_dir), "--models", str(tmp_path / "no_model")]
    argv += ["--training-log", str(summary), "--out", str(out)]
    assert make_results.main(argv) == 0
    text = out.read_text()

    assert "* model: not available" in text
    assert _row(text, "Single person", "LDP (this project)")[0] == "not available"
    # The measured frozen rows reproduce spec §7 (an oracle outside this script).
    single = _row(text, "Single person", "frozen pose (measured)")
    group = _row(text, "Group", "frozen pose (measured)")
    assert [float(c) for c in single[:3]] == pytest.approx([0.418, 0.412, 0.798], abs=0.0015)
    assert [float(c) for c in group[:3]] == pytest.approx([0.215, 0.199, 0.437], abs=0.0015)
    assert single[5:] == ["13", "13", "897"] and group[5:7] == ["14", "64"]
    gt_single = _row(text, "Single person", "ground truth (recorded motion)")[4]
    assert float(gt_single) == pytest.approx(0.009, abs=0.0015)
    assert _row(text, "Group", "paper: LDP")[0] == "0.106"
    assert _row(text, "Single person", "paper: best baseline (siMLPe)")[0] == "0.130"
    assert _row(text, "Data efficiency (MPJPE m, eval split)", "single")[1:] == [
        "not available", "0.097", "0.207"
    ]  # fmt: skip
    assert "| weak | frozen pose (measured) | 0.236" in text

    commit = subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True
    ).stdout.strip()
    assert f"* git commit: {commit}" in text
    assert re.search(r"^\* date: \d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\+00:00$", text, re.M)
    command = ".venv/bin/python scripts/reports/make_results.py --data"
    assert f"* command: `{command} {shlex.quote(str(data_dir))}" in text

    assert "| wall time | 125 s (2.1 min) |" in text
    assert "| machine | test machine |" in text
    assert _row(text, "Training", "ipm_single")[:2] == ["60", "0.1234"]
    assert "ipm_single / val_hip: 9 entries" in text and "* odd: [1, 2]" in text
    assert f"wrote {out} and {out.parent / 'results.json'}" in capsys.readouterr().err

    # results.json: the same numbers at full precision, the page's provenance, and the
    # page's tables render from it exactly.
    document = json.loads((out.parent / "results.json").read_text())
    assert set(document["results"]["single"]) == {"frozen"}
    frozen = document["results"]["single"]["frozen"]["metrics"]
    assert f"{frozen['mpjpe']:.3f}" == single[0] and frozen["person_frames"] == 897
    assert f"* command: `{document['command']}`" in text
    for scenario in ("single", "group"):
        evals = document["results"][scenario]
        block = make_results.scenario_section(scenario, evals, document["names"])
        assert "\n".join(block) in text
    assert document["data_dir"] == display_path(data_dir)


def test_training_section_tolerates_any_shape(make_results):
    assert "No training summary" in "\n".join(make_results.training_section(None, None))
    assert "nothing to report" in "\n".join(make_results.training_section([1], "x.json"))
    lines = "\n".join(make_results.training_section({"stages": "done", "note": None}, "s"))
    assert "Stages: done" in lines and "| note | None |" in lines
    assert "wall time" not in lines


@pytest.mark.data
def test_broken_model_or_log_is_a_clear_error(make_results, data_dir, tmp_path, capsys):
    model = tmp_path / "model"
    model.mkdir()
    (model / "ldp.json").write_text("{not json")
    out = tmp_path / "RESULTS.md"
    argv = ["--data", str(data_dir), "--out", str(out)]
    assert make_results.main([*argv, "--models", str(model)]) == 2
    assert capsys.readouterr().err.startswith("make_results: error:")
    assert make_results.main([*argv, "--models", str(model / "ldp.json")]) == 2
    assert "expected a model folder, got the file" in capsys.readouterr().err
    missing = str(tmp_path / "none.json")
    assert make_results.main([*argv, "--models", str(tmp_path), "--training-log", missing]) == 2
    assert "training summary" in capsys.readouterr().err
    assert not out.exists()


def test_program_reports_user_errors_without_traceback(tmp_path):
    argv = ["--data", str(tmp_path / "nowhere"), "--models", "m", "--out", "r.md"]
    done = subprocess.run(
        [sys.executable, str(SCRIPT), *argv], capture_output=True, text=True, cwd=tmp_path
    )
    assert done.returncode == 2
    assert done.stderr.startswith("make_results: error: FZJ Push data folder not found")
    assert "Traceback" not in done.stderr and not (tmp_path / "r.md").exists()


def test_figures_are_embedded_with_relative_links_and_captions(make_results, tmp_path):
    img = tmp_path / "docs" / "img"
    img.mkdir(parents=True)
    for name in ("b_extra.png", "trajectories.png", "forces_group_row_1_1.png"):
        (img / name).write_bytes(b"\x89PNG\r\n\x1a\n")
    index = {
        "model": "models/",
        "commit": "abc123",
        "command": "python scripts/reports/plot_results.py --models models/ --out docs/img/",
        "figures": [
            {"file": "trajectories.png", "caption": "Hip x(t): predicted vs recorded."},
            {"file": "forces_group_row_1_1.png", "caption": "group/row_1/1: net force."},
            {"file": "gone.png", "caption": "a picture that no longer exists"},
        ],
    }
    (img / "index.json").write_text(json.dumps(index))
    figures = make_results.find_figures(img, tmp_path / "docs")
    assert [f["link"] for f in figures["items"]] == [
        "img/trajectories.png", "img/forces_group_row_1_1.png", "img/b_extra.png"
    ]  # fmt: skip
    text = "\n".join(make_results.figures_section(figures))
    assert text.startswith("## Figures")
    assert "![Hip x(t)](img/trajectories.png)\n\n*Hip x(t): predicted vs recorded.*" in text
    assert "![b_extra.png](img/b_extra.png)" in text and "gone.png" not in text
    assert "with the model `models/` at commit abc123" in text
    # from a page elsewhere, the links still point at the same files
    elsewhere = make_results.find_figures(img, tmp_path / "out")
    assert elsewhere["items"][0]["link"] == "../docs/img/trajectories.png"


def test_no_figures_means_no_figures_section(make_results, tmp_path):
    assert make_results.figures_section(make_results.find_figures(tmp_path / "no", tmp_path)) == []
    (tmp_path / "img").mkdir()
    (tmp_path / "img" / "index.json").write_text("{}")
    assert make_results.find_figures(tmp_path / "img", tmp_path)["items"] == []
    (tmp_path / "img" / "a.png").write_bytes(b"png")
    (tmp_path / "img" / "index.json").write_text("{broken")
    text = "\n".join(
        make_results.figures_section(make_results.find_figures(tmp_path / "img", tmp_path))
    )
    assert "no index.json with captions" in text and "![a.png](img/a.png)" in text


def _fold(subject, mpjpe, frozen_mpjpe, eval_trials=None):
    metrics = {"mpjpe": mpjpe, "hip_ade": mpjpe / 2, "hip_fde": mpjpe * 2, "fse": 0.01,
               "person_frames": 100}  # fmt: skip
    frozen = {**metrics, "mpjpe": frozen_mpjpe}
    fold = {"subject": subject, "fit_trials": 25, "validation_trials": 9, "test_trials": 10,
            "training_seconds": 300.0}  # fmt: skip
    fold["all_trials"] = {"fold": {"metrics": metrics}, "frozen": {"metrics": frozen}}
    if eval_trials:
        fold["eval_trials"] = {"trials": eval_trials, **{
            k: {"metrics": {**metrics, "mpjpe": v}} for k, v in
            (("fold", mpjpe), ("shipped", 0.1), ("frozen", frozen_mpjpe))}}  # fmt: skip
    return fold


def test_loso_section_reports_each_fold_and_the_mean(make_results):
    loso = {"command": "python scripts/loso.py --json x.json", "commit": "abc", "models": "m",
            "config": {"single": {"iterations": 600}},
            "folds": [_fold("X05", 0.2, 0.5, eval_trials=3), _fold("X07", 0.4, 0.3)]}  # fmt: skip
    text = "\n".join(make_results.loso_section(loso, "docs/loso.json"))
    section = "Generalisation to new people (leave-one-subject-out, single person)"
    assert text.startswith(f"## {section}")
    assert _row(text, section, "X05")[:4] == ["25 / 9 / 10", "100", "0.200", "0.100"]
    mean = _row(text, section, "mean ± std over 2 folds")
    # sample std of 0.2 and 0.4 is 0.1414; of the frozen 0.5 and 0.3 as well
    assert mean[2] == "0.300 ± 0.141" and mean[6] == "0.400 ± 0.141"
    assert "| X05 | 3 | 0.200 / 0.100 / 0.400 | 0.100 / 0.100 / 0.400 |" in text
    assert "X07 | 10 |" not in text and "600-iteration schedule" in text
    assert "IPM checkpoint rule: validation hipADE." in text
    # The shipped recipe: a fixed stop with a weight average on every fit trial.
    loso["config"] = {
        "single_fit": "all",
        "single": {
            "iterations": 900,
            "stop_iteration": 440,
            "average_from": 340,
            "input_noise": 0.05,
        },
    }
    text = "\n".join(make_results.loso_section(loso, "docs/loso.json"))
    assert "input noise σ 0.05" in text
    assert (
        "IPM checkpoint rule: none: a fixed stop, the average of the weights of "
        "iterations 340–440 of the 900-iteration schedule, fitted on every trial of the "
        "three."
    ) in text
    assert make_results.loso_section(None, None) == []


def test_seeds_join_the_headline_table_and_their_section(make_results):
    stat = lambda m, s: {"mean": m, "std": s, "n": 3}  # noqa: E731
    name = make_results.HEADLINE_SEEDS  # the shipped recipe's variant
    ev = {k: stat(0.12, 0.004) for k in ("mpjpe", "hip_ade", "hip_fde", "fse")}
    variant = {"command": f"python scripts/seeds.py --name {name}",
               "seeds": [{"seed": i} for i in range(3)],
               "summary": {"single": {"val_hip_ade": stat(0.09, 0.01)},
               "evaluation": {"single": {"validation": ev, "eval": ev}}}}  # fmt: skip
    frozen = {k: 0.5 for k in ("mpjpe", "hip_ade", "hip_fde", "fse")}
    grouped = {
        **variant,
        "group": True,
        "summary": {
            **variant["summary"],
            "evaluation": {
                **variant["summary"]["evaluation"],
                "group": {"validation": ev, "eval": ev},
            },
        },
    }
    seeds = {"variants": {name: variant, "other": grouped},
             "frozen": {"single": {"validation": frozen, "eval": frozen}}}  # fmt: skip
    evals = {"model": {"metrics": {k: 0.1 for k in ("mpjpe", "hip_ade", "hip_fde", "mble", "fse",
             "fse_ground_truth", "trials", "sequences", "person_frames")}}}  # fmt: skip
    block = "\n".join(make_results.scenario_section("single", evals, {"model": "LDP"}, seeds))
    row = _row(block, "Single person", "LDP, 3 seeds of the IPM stage (mean ± std)")
    assert row[:5] == ["0.120 ± 0.004"] * 3 + ["—", "0.120 ± 0.004"]
    assert "seeds of the IPM" not in "\n".join(
        make_results.scenario_section("group", evals, {"model": "LDP"}, seeds)
    )  # the headline variant has no group stage
    headline = {**seeds, "variants": {name: grouped}}
    block = "\n".join(make_results.scenario_section("group", evals, {"model": "LDP"}, headline))
    assert _row(block, "Group", "LDP, 3 seeds of the IPM stages (mean ± std)")[0] == "0.120 ± 0.004"
    text = "\n".join(make_results.seeds_section(seeds, "docs/seeds.json"))
    assert _row(text, "Seeds", "`other`")[:2] == ["0, 1, 2", "0.090 ± 0.010"]
    assert _row(text, "Seeds", "`other`")[-1] == " / ".join(["0.120 ± 0.004"] * 3)
    assert _row(text, "Seeds", f"`{name}`")[-2:] == ["—", "—"]
    assert f"* `{name}`: `python scripts/seeds.py --name {name}`" in text
    # A variant whose single-person IPM fitted the carve shows no validation MPJPE / FSE.
    fitted = {**grouped, "seeds": [{"seed": i, "single_fit": "all"} for i in range(3)]}
    text = "\n".join(make_results.seeds_section({**seeds, "variants": {"fit": fitted}}, "x"))
    assert _row(text, "Seeds", "`fit`")[3:5] == ["fitted", "fitted"]
    assert _row(text, "Seeds", "frozen pose (same trials)")[1:3] == ["0.500"] * 2


def test_quarter_model_is_compared_with_standing_still(make_results):
    m = lambda a, b, c: {"metrics": {"mpjpe": a, "hip_ade": b, "hip_fde": c}}  # noqa: E731
    results = {"single": {"model_25": m(0.3, 0.3, 0.9), "frozen": m(0.4, 0.4, 0.8)},
               "group": {"frozen": m(0.2, 0.2, 0.4)}}  # fmt: skip
    text = "\n".join(make_results.quarter_vs_frozen(results))
    assert "| single | hipFDE m | 0.900 | 0.800 | not better |" in text
    assert "| single | MPJPE m | 0.300 | 0.400 | better |" in text and "group" not in text


def test_a_carried_artist_stage_is_said_in_the_training_section(make_results):
    summary = {"seconds": 60.0, "stages": {"artist": {"seconds": 5.0}}}
    carried = {"run_id": "819415a1ff", "sha256": "d79476748d7ae906f265"}
    text = "\n".join(make_results.training_section(summary, "s.json", carried))
    assert "carried unchanged from another model set (network `d79476748d7a…`" in text
    assert "trained onto a set of run `819415a1…`" in text
    assert "carried" not in "\n".join(make_results.training_section(summary, "s.json"))
