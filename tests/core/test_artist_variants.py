"""scripts/studies/artist_variants.py summarise: the numbers it reads from realism reports
and the selection rule (most passed targets, then the lower MPJPE), validation only."""

from __future__ import annotations

import copy
import json

import pytest

from ._synthetic import load_script

variants = load_script("studies/artist_variants")


def _row(name, artist, recording="0.0", ok=True):
    return {"row": name, "values": {"artist": artist, "recording": recording}, "pass": ok}


def _report(tmp_path, name, mpjpe="0.110 / 0.080", continuity=0.02, hops=0):
    report = {
        "split": "validation",
        "model_id": name,
        "model_dir": str(tmp_path / name),
        "rows": [
            _row("single MPJPE / hipADE (m)", mpjpe),
            _row("group MPJPE / hipADE (m)", "0.100 / 0.090"),
            _row("single hip travel at the recording's end, mean (m)", "0.5", "0.6"),
            _row("single hip travel 0.25 s after the onset, mean (m)", "0.08", "0.06"),
            _row("group: pushed person travels ≥ 0.8× anybody else", "12 / 12"),
            {"row": "single peak hip speed, mean (m/s)", "values": {"artist": "0.6"}},
        ],
        "extras": {
            "continuity": {"max_change_m": continuity,
                           "line": {"travel_m": [0.4, 0.3], "pushed_share": 1.2},
                           "other_scenes": {"a.json": {"push ×1.01": {"max_change_m": 0.5}}}},
            "side_pushes": {"+90": {"hops": hops, "crossed_people": 0, "under_floor_people": 0}},
            "long_shots": {"summary": {"at_rest_in_time": 3, "scenes": 3, "natural": 4,
                                       "people": 4}},
            "bystanders": {"pushed_travel_m": 1.9},
        },
    }  # fmt: skip
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(report))
    return report, path


def test_summary_reads_the_report_and_counts_the_targets(tmp_path):
    report, _ = _report(tmp_path, "a")
    row = variants.summarise_one("a", report)
    assert row["single_mpjpe"] == pytest.approx(0.110) and row["group_mpjpe"] == 0.100
    assert row["travel"] == {"artist": 0.5, "recording": 0.6}
    assert row["continuity_line5_cm"] == pytest.approx(2.0)
    assert row["continuity_other_cm"] == pytest.approx(50.0)
    # 5 table rows with a verdict + rest + natural end + side pushes + continuity + line
    assert (row["passed"], row["checks"]) == (9, 10)
    worse = copy.deepcopy(report)
    worse["rows"][0]["pass"] = False
    assert variants.summarise_one("b", worse)["passed"] == 8


def test_the_rule_prefers_passed_targets_then_mpjpe(tmp_path, capsys):
    _, a = _report(tmp_path, "a", mpjpe="0.120 / 0.08")
    _, b = _report(tmp_path, "b", mpjpe="0.100 / 0.07", hops=2)  # better MPJPE, hops
    _, c = _report(tmp_path, "c", mpjpe="0.110 / 0.08")
    out = tmp_path / "summary.json"
    assert variants.main(["summarise", f"a={a}", f"b={b}", f"c={c}", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["label"] for r in rows if r["chosen"]] == ["c"]
    assert "chosen" in capsys.readouterr().out


def test_the_eval_split_is_refused(tmp_path):
    report, path = _report(tmp_path, "a")
    report["split"] = "eval"
    path.write_text(json.dumps(report))
    with pytest.raises(SystemExit, match="validation only"):
        variants.main(["summarise", f"a={path}"])


GATE_LOG = """\
_ test_travel_grows[0.0] _

>       assert stats[0]["travel_m"] < 0.05
E       AssertionError: a light nudge is a sway, not a walk
__ test_a_small_change[push 1 % weaker] __
[XPASS(strict)] a first step 5 ms later: 1.04 cm
=========================== short test summary info ============================
FAILED tests/core/test_plausibility.py::test_travel_grows[0.0] - AssertionError: a light
FAILED tests/core/test_artist_dynamics.py::test_a_small_change[push 1 % weaker]
2 failed, 18 passed, 1 xfailed in 60.00s
"""


def test_the_gate_reads_failures_and_counts_passing_strict_xfails_as_better():
    gate = variants.gate_result(GATE_LOG)
    assert not gate["passed"]
    assert gate["failed"] == ["tests/core/test_plausibility.py::test_travel_grows[0.0]"]
    assert gate["better"] == [
        "tests/core/test_artist_dynamics.py::test_a_small_change[push 1 % weaker]"
    ]
    plausibility = "FAILED tests/core/test_plausibility.py::test_travel_grows[0.0] - "
    only_better = GATE_LOG.replace(plausibility + "AssertionError: a light\n", "")
    assert variants.gate_result(only_better)["passed"]
    assert variants.gate_result("20 passed, 3 xfailed in 100.31s")["passed"]


def test_with_gate_logs_only_variants_that_passed_them_can_be_chosen(tmp_path):
    _, a = _report(tmp_path, "a", mpjpe="0.120 / 0.08")
    _, b = _report(tmp_path, "b", mpjpe="0.100 / 0.07")  # better, but fails its gate
    (tmp_path / "a.log").write_text("20 passed in 1.0s")
    (tmp_path / "b.log").write_text(GATE_LOG)
    out = tmp_path / "summary.json"
    args = ["summarise", f"a={a}", f"b={b}", "--json", str(out),
            "--gate", f"a={tmp_path / 'a.log'}", "--gate", f"b={tmp_path / 'b.log'}"]  # fmt: skip
    assert variants.main(args) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["label"] for r in rows if r["chosen"]] == ["a"]
    assert rows[1]["gate"]["failed"] and not rows[0]["gate"]["failed"]


def test_a_geometric_sweep_is_written_as_its_rule_and_other_options_as_given():
    sweep = [3.0 * 1.5**k for k in range(10)]
    assert variants._option("sweep_impulses", sweep) == "sweep_impulses 3·1.5^k N·s, k ≤ 9"
    assert variants._option("sweep_impulses", [3.0, 4.5, 9.0]) == "sweep_impulses [3.0, 4.5, 9.0]"
    assert variants._option("sweep_people", 4) == "sweep_people 4"


def test_a_later_round_keeps_the_earlier_rows_and_replaces_a_label_given_again(tmp_path):
    _, a = _report(tmp_path, "a", mpjpe="0.120 / 0.08")
    _, b = _report(tmp_path, "b", mpjpe="0.100 / 0.07")
    (tmp_path / "a.log").write_text("20 passed in 1.0s")
    (tmp_path / "b.log").write_text(GATE_LOG)
    first = tmp_path / "first.json"
    gates = ["--gate", f"a={tmp_path / 'a.log'}", "--gate", f"b={tmp_path / 'b.log'}"]
    variants.main(["summarise", f"a={a}", f"b={b}", "--json", str(first), *gates])
    _, c = _report(tmp_path, "c", mpjpe="0.090 / 0.07")
    _, b2 = _report(tmp_path, "b2", mpjpe="0.130 / 0.09")
    later = tmp_path / "later.json"
    args = ["summarise", "--keep", str(first), f"c={c}", f"b={b2}", "--json", str(later)]
    assert variants.main(args) == 0
    record = json.loads(later.read_text())
    rows = record["rows"]
    assert [r["label"] for r in rows] == ["a", "c", "b"]
    assert rows[2]["single_mpjpe"] == pytest.approx(0.130) and "gate" not in rows[2]
    # the kept rows carry their gates: c and the new b have none, so only a can be chosen
    assert [r["label"] for r in rows if r["chosen"]] == ["a"]
    assert record["kept_from"] == [json.loads(first.read_text())["command"]]


def test_presets_copies_the_set_with_its_presets_scaled_and_a_valid_manifest(tmp_path):
    from ldp_core.predict import ScenePredictor

    from ..conftest import REPO_ROOT

    shipped = ScenePredictor(REPO_ROOT / "models").presets()["force_N"]
    out = tmp_path / "x1.2"
    assert variants.main(["presets", "--models", str(REPO_ROOT / "models"), "--out", str(out),
                          "--scale", "1.2"]) == 0  # fmt: skip
    scaled = ScenePredictor(out).presets()["force_N"]  # reads the manifest, checks it
    assert scaled == pytest.approx({k: 1.2 * v for k, v in shipped.items()}, abs=1e-3)
    assert json.loads((out / "variant.json").read_text())["options"] == {"presets_scale": 1.2}
    assert not (out / "fraction_25").exists()
    with pytest.raises(SystemExit, match="exists"):
        variants.main(["presets", "--models", str(REPO_ROOT / "models"), "--out", str(out),
                       "--scale", "1.2"])  # fmt: skip
    with pytest.raises(SystemExit, match="must be > 0"):
        variants.main(["presets", "--out", str(tmp_path / "bad"), "--scale", "0"])
    assert not (tmp_path / "bad").exists()


def test_rows_differing_only_in_seed_are_summed_up_as_one_recipe(capsys):
    def row(label, options, passed, single, gate=None):
        r = {"label": label, "options": options, "passed": passed, "single_mpjpe": single,
             "group_mpjpe": 0.1}  # fmt: skip
        if gate is not None:
            r["gate"] = {"passed": gate}
        return r

    rows = [
        {"label": "shipped", "passed": 19, "single_mpjpe": 0.11, "group_mpjpe": 0.1},
        row("a", {"w": 1}, 19, 0.10, gate=False),
        row("b", {"w": 2}, 18, 0.12),
        row("a1", {"w": 1, "seed": 1}, 17, 0.12, gate=True),
        row("a2", {"seed": 2, "w": 1}, 18, 0.11),
    ]
    (group,) = variants.recipes(rows)  # b has one seed, shipped no options
    assert group["labels"] == ["a", "a1", "a2"] and group["seeds"] == [0, 1, 2]
    assert group["passed"] == pytest.approx((18.0, 1.0))
    assert group["single_mpjpe"] == pytest.approx((0.11, 0.01))
    assert group["gates"] == "1 / 2"
    assert "| a, a1, a2 | 0, 1, 2 | 18.0 ± 1.0 | 0.110 ± 0.010 |" in variants.recipes_markdown(
        [group]
    )
