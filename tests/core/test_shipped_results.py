"""The shipped models reproduce the committed docs/RESULTS.md numbers (eval split).

``scripts/reports/make_results.py`` writes ``docs/results.json`` together with the page. Here
(1) the page's result tables must be exactly the ones rendered from ``results.json``, and
(2) evaluating ``models/`` and ``models/fraction_25/`` now, with the same predictors and
the same evaluation code as the script, must give the same numbers at the page's finest
printed precision (4 decimals, the targets table) and the same counts. A code change that
alters the shipped model's predictions therefore fails here until the page is regenerated
by its command. Runtime: 14.4 s on this project's 2-core machine (both scenarios, four
predictors; `pytest tests/core/test_shipped_results.py`).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ldp_core.data import resolve_data_dir

from ._synthetic import load_script

REPO_ROOT = Path(__file__).resolve().parents[2]
PAGE = REPO_ROOT / "docs" / "RESULTS.md"
RESULTS = REPO_ROOT / "docs" / "results.json"
METRICS = ("mpjpe", "hip_ade", "hip_fde", "mble", "fse", "fse_ground_truth")
COUNTS = ("trials", "sequences", "person_frames")

pytestmark = pytest.mark.data


@pytest.fixture(scope="module")
def make_results():
    return load_script("reports/make_results")


@pytest.fixture(scope="module")
def committed() -> dict:
    return json.loads(RESULTS.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def reproduced(make_results, committed, data_dir) -> dict:
    """The evaluations of ``make_results.main`` for the committed page, run now."""
    data_dir = resolve_data_dir(data_dir)
    assert make_results.data_fingerprint(data_dir) == committed["data_hash"], (
        "the FZJ Push data differ from the data the committed page was made with"
    )
    predictors = make_results.build_predictors(
        REPO_ROOT / committed["model"], REPO_ROOT / committed["model_25"]
    )
    return make_results.run_evaluations(data_dir, predictors)


def test_page_tables_are_rendered_from_results_json(make_results, committed):
    page = PAGE.read_text(encoding="utf-8")
    results, names = committed["results"], committed["names"]
    assert set(results) == {"single", "group"}
    assert set(results["single"]) == {"model", "model_raw", "model_25", "frozen"}
    seeds = committed.get("seeds")
    for scenario in results:
        block = "\n".join(make_results.scenario_section(scenario, results[scenario], names, seeds))
        assert block in page, f"scenario_section({scenario}) differs from the page"
        block = "\n".join(make_results.label_section(scenario, results[scenario], names))
        assert block in page, f"label_section({scenario}) differs from the page"
    for doc in committed.get("loso") or []:
        assert "\n".join(make_results.loso_section(doc, None, heading=False)[1:]) in page
    if seeds:
        assert "\n".join(make_results.seeds_section(seeds, "x")[3:]) in page
    targets = "\n".join(make_results.targets_section(results))
    assert targets.startswith("## Targets") and targets in page
    efficiency = "\n".join(make_results.efficiency_section(results))
    assert efficiency in page
    assert f"* git commit: {committed['commit']}" in page
    assert f"* command: `{committed['command']}`" in page


def _rounded(block: dict) -> dict:
    return {
        **{k: f"{block[k]:.4f}" for k in METRICS},
        **{k: block[k] for k in COUNTS},
    }


def test_shipped_models_reproduce_the_committed_numbers(committed, reproduced):
    differences = []
    for scenario, evals in committed["results"].items():
        for name, old in evals.items():
            new = reproduced[scenario][name]
            pairs = [("all", old["metrics"], new["metrics"])]
            assert list(new["by_label"]) == list(old["by_label"]), (scenario, name)
            pairs += [(lab, old["by_label"][lab], new["by_label"][lab]) for lab in old["by_label"]]
            for label, a, b in pairs:
                want, got = _rounded(a), _rounded(b)
                differences += [
                    f"{scenario}/{name}/{label} {key}: page {want[key]}, now {got[key]}"
                    for key in want
                    if want[key] != got[key]
                ]
    assert not differences, "shipped results changed; regenerate docs/RESULTS.md:\n" + "\n".join(
        differences
    )


def test_model_rows_are_better_than_standing_still_where_the_page_says(committed):
    """The committed full model beats the frozen pose on every pose metric; a page
    generated from a broken model (e.g. a set that did not load) cannot pass."""
    for scenario, evals in committed["results"].items():
        model, frozen = evals["model"]["metrics"], evals["frozen"]["metrics"]
        for key in ("mpjpe", "hip_ade", "hip_fde"):
            assert model[key] < 0.6 * frozen[key], (scenario, key)
        assert model["mble"] < 1e-6
