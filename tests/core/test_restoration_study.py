"""scripts/studies/restoration_study.py report: the table and the rule, on made-up run results."""

from __future__ import annotations

import json

import pytest

from ._synthetic import load_script

pytest.importorskip("torch")  # the script imports the training code


def _result(variant: str, seed: int, single: float, group: float, fse: float = 0.005) -> dict:
    def metrics(mpjpe, fse_value):
        return {"mpjpe": mpjpe, "hip_ade": 0.09, "hip_fde": 0.2, "fse": fse_value,
                "fse_ground_truth": 0.01}  # fmt: skip

    prediction = {}
    for scenario, value in (("single", single), ("group", group)):
        prediction[f"{scenario}_raw"] = metrics(value + 0.001, 0.3)
        prediction[f"{scenario}_clean"] = metrics(value, fse)
        prediction[f"{scenario}_body"] = {"mpjpe": 0.04}
        prediction[f"{scenario}_body_frozen"] = {"mpjpe": 0.05}
    return {
        "variant": variant, "seed": seed, "settings": {}, "ipm_from": "models/",
        "train_seconds": 60.0, "command": "python scripts/studies/restoration_study.py train",
        "recorded_ipm": {"mpjpe_all": 0.03, "mpjpe_lower": 0.03, "mpjpe_upper": 0.03},
        "prediction": prediction,
    }  # fmt: skip


def _write_runs(root, results):
    for r in results:
        folder = root / r["variant"] / f"seed_{r['seed']}"
        folder.mkdir(parents=True)
        (folder / "result.json").write_text(json.dumps(r))


def _report(tmp_path, results):
    study = load_script("studies/restoration_study")
    runs = tmp_path / "runs"
    _write_runs(runs, results)
    doc = tmp_path / "doc.md"
    doc.write_text(
        "# Doc\n\n<!-- restoration-study:begin -->\nold\n<!-- restoration-study:end -->\n"
    )
    out = tmp_path / "study.json"
    assert study.main(["report", "--runs", str(runs), "--json", str(out), "--doc", str(doc)]) == 0
    return json.loads(out.read_text()), doc.read_text()


def test_report_picks_the_lower_mean_mpjpe_and_replaces_the_block(tmp_path):
    results = [_result("recorded", s, 0.111 + 0.001 * s, 0.107) for s in range(3)]
    results += [_result("both", s, 0.108 + 0.001 * s, 0.104) for s in range(3)]
    summary, text = _report(tmp_path, results)
    assert summary["chosen"] == "both"
    both = summary["summary"]["both"]["val. MPJPE single (cleanup)"]
    assert both["mean"] == pytest.approx(0.109) and both["std"] == pytest.approx(0.001)
    assert "old" not in text and text.count("<!-- restoration-study:begin -->") == 1
    assert "**`both`**" in text and "| ↳ seed 2 (1.0 min) |" in text


def test_report_rules_out_a_variant_whose_feet_skate(tmp_path):
    results = [_result("recorded", s, 0.111, 0.107) for s in range(2)]
    results += [_result("both", s, 0.105, 0.100, fse=0.05) for s in range(2)]  # > 2 × 0.01
    summary, _ = _report(tmp_path, results)
    assert summary["chosen"] == "recorded"
