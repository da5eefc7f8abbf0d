"""scripts/studies/kfold.py's folds: the carve rule at every offset, over training trials only."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from ldp_core.errors import DataError

from ._synthetic import load_script

kfold = load_script("studies/kfold")


def _trials(sizes: dict[str, int], split: str = "train") -> list:
    return [
        SimpleNamespace(name=f"single/{s}/{i}", setting=s, split=split)
        for s, n in sizes.items()
        for i in range(n)
    ]


def test_member_i_of_each_subject_goes_to_fold_i_mod_k():
    trials = _trials({"A": 5, "B": 3})
    folds = kfold.carve_folds(trials, 3)
    assert [[t.name for t in f] for f in folds] == [
        ["single/A/0", "single/A/3", "single/B/0"],
        ["single/A/1", "single/A/4", "single/B/1"],
        ["single/A/2", "single/B/2"],
    ]


def test_a_bad_k_or_an_eval_trial_is_refused():
    trials = _trials({"A": 5, "B": 3})
    for k in (1, 4):
        with pytest.raises(DataError, match="--folds must be in 2 … 3"):
            kfold.carve_folds(trials, k)
    with pytest.raises(DataError, match=r"single/A/0 \(eval\)"):
        kfold.carve_folds(_trials({"A": 3}, split="eval"), 2)
    with pytest.raises(DataError, match="--fold 3"):
        kfold.fold_split(trials, 3, 3)


@pytest.mark.data
def test_the_folds_partition_the_training_trials_and_fold_1_of_4_is_the_carve(data_dir):
    from ldp_core.data import load_trials
    from ldp_core.training.splits import carve_validation

    train = load_trials(data_dir, "single", "train")
    eval_names = {t.name for t in load_trials(data_dir, "single", "eval")}
    names = [t.name for t in train]
    subjects = {t.setting for t in train}
    for k in (4, 5):
        folds = kfold.carve_folds(train, k)
        dealt = [t.name for f in folds for t in f]
        assert sorted(dealt) == sorted(names) and len(set(dealt)) == len(names)
        assert not set(dealt) & eval_names
        assert all({t.setting for t in f} == subjects for f in folds)
        for j in range(k):
            fit, val, held = kfold.fold_split(train, k, j)
            assert val is held and sorted(t.name for t in fit + held) == sorted(names)
            fit_in, val_in, held_in = kfold.fold_split(train, k, j, "inner")
            assert [t.name for t in held_in] == [t.name for t in held]
            assert sorted(t.name for t in fit_in + val_in) == sorted(t.name for t in fit)
            assert [t.name for t in val_in] == [t.name for t in carve_validation(fit)[1]]
    fit, val = carve_validation(train)
    fold_fit, fold_val, _ = kfold.fold_split(train, 4, 1)
    assert [t.name for t in fold_val] == [t.name for t in val]
    assert [t.name for t in fold_fit] == [t.name for t in fit]  # same order: same batches


def test_each_checkpoint_rule_picks_from_the_history():
    history = {"val_hip_ade": [[0, 0.3], [20, 0.1], [40, 0.1], [60, 0.12], [80, 0.2]],
               "val_hip_fde": [[0, 0.6], [20, 0.5], [40, 0.4], [60, 0.3], [80, 0.35]]}  # fmt: skip
    rules = kfold.checkpoint_rules(history)
    assert rules["ade"] == {"iteration": 20, "hip_ade": 0.1, "hip_fde": 0.5}  # first of a tie
    assert rules["ade_plus_fde"] == {"iteration": 60, "hip_ade": 0.12, "hip_fde": 0.3}
    assert rules["last"] == {"iteration": 80, "hip_ade": 0.2, "hip_fde": 0.35}


def test_the_table_shows_every_fold_and_the_mean():
    def fold(j, ade):
        history = {"val_hip_ade": [[0, 0.5], [10, ade], [20, ade + 0.1]],
                   "val_hip_fde": [[0, 0.9], [10, 2 * ade], [20, ade + 0.2]]}  # fmt: skip
        m = {"hip_ade": ade, "hip_fde": 2 * ade, "mpjpe": ade + 0.01, "mble": 0, "fse": 0}
        return {"fold": j, "held_out_trials": ["a"] * (j + 7), "best_iteration": 10,
                "held_out": m, "frozen": dict.fromkeys(kfold.METRIC_KEYS, 0.5),
                "rules": kfold.checkpoint_rules(history)}  # fmt: skip

    folds = [fold(0, 0.1), fold(1, 0.2)]
    entry = {"k": 2, "select": "held-out", "folds": folds, "summary": kfold.summarise(folds)}
    lines = kfold.markdown_table("baseline", entry).splitlines()
    assert lines[0].startswith("`baseline` (2 folds, checkpoint chosen on the held-out fold")
    assert lines[4] == "| 0 | 7 | 10 | 0.1000 | 0.2000 | 0.1100 | 0.5000 | 0.5000 |"
    assert lines[5].startswith("| 1 | 8 | 10 | 0.2000 | 0.4000 | 0.2100 |")
    assert lines[6].startswith("| mean ± std | | | 0.1500 ± 0.0707 | 0.3000 ± 0.1414 |")
    assert lines[12] == (
        "| 0 | 0.1000 / 0.2000 (10) | 0.1000 / 0.2000 (10) | 0.2000 / 0.3000 (20) |"
    )
    assert lines[14].startswith("| mean ± std | 0.1500 ± 0.0707 / 0.3000 ± 0.1414 |")
    assert len(lines) == 15
    inner = kfold.markdown_table("baseline-inner", {**entry, "select": "inner"}).splitlines()
    assert "inner carve" in inner[0] and len(inner) == 7


def test_the_tables_replace_what_stands_between_the_markers_only():
    doc = f"intro\n{kfold.BEGIN}\nold table\n{kfold.END}\nafter\n"
    assert kfold.into_doc(doc, "| new |\n") == (
        f"intro\n{kfold.BEGIN}\n\n| new |\n\n{kfold.END}\nafter\n"
    )
    for bad in ("no markers\n", f"{kfold.END}\n{kfold.BEGIN}\n", doc + kfold.BEGIN + "\n"):
        with pytest.raises(DataError, match="--doc: needs one line"):
            kfold.into_doc(bad, "x")


def test_seeds_have_their_own_entries_and_pair_with_baseline_of_the_same_seed():
    def args(variant, seed=0, select="held-out"):
        return SimpleNamespace(variant=variant, seed=seed, select=select)

    assert kfold.entry_name(args("baseline")) == "baseline"
    assert kfold.entry_name(args("noise", 1)) == "noise-seed1"
    assert kfold.entry_name(args("noise", 2, "inner")) == "noise-inner-seed2"

    def entry(ades):
        return {"folds": [{"fold": j, "held_out": {"hip_ade": a, "hip_fde": 2 * a}}
                          for j, a in enumerate(ades)]}  # fmt: skip

    variants = {"baseline": entry([0.10, 0.20]), "noise": entry([0.08, 0.21]),
                "baseline-seed1": entry([0.12, 0.20]), "noise-seed1": entry([0.11, 0.15]),
                "fde-seed3": entry([0.1, 0.1])}  # fmt: skip
    rows = [r for r in kfold.paired_table(variants).splitlines() if r.startswith("| `")]
    assert rows == [
        "| `noise` | seed 0 | -0.0200 +0.0100 | -0.0050 | -0.0100 | 1 / 2 |",
        "| `noise-seed1` | seed 1 | -0.0100 -0.0500 | -0.0300 | -0.0600 | 2 / 2 |",
    ]  # fde-seed3 has no baseline-seed3 to pair with
    assert kfold.paired_table({"baseline": entry([0.1])}) == ""


def test_the_fixed_iteration_rule_reads_the_folds_mean_curve():
    def fold(points):
        return {"history": {"val_hip_ade": [[0, 0.5], *points]}}

    entry = {"folds": [fold([[20, 0.3], [40, 0.1], [60, 0.2]]),
                       fold([[20, 0.1], [40, 0.2], [60, 0.4]])]}  # fmt: skip
    its, means = zip(*kfold.fold_mean_curve(entry), strict=True)
    assert its == (0, 20, 40, 60) and means == pytest.approx([0.5, 0.2, 0.15, 0.3])
    rows = kfold.fixed_iteration_table({"noise": entry}).splitlines()
    assert rows[-1] == "| `noise` | 40 | 0.1500 | 60 | 0.3000 |"
    ragged = {"folds": [fold([[20, 0.3]]), fold([[20, 0.1], [40, 0.2]])]}  # 40: one fold only
    assert [it for it, _ in kfold.fold_mean_curve(ragged)] == [0, 20]
    assert kfold.fixed_iteration_table({}) == ""
