"""scripts/reports/realism_report.py: the protocol's table on two validation trials (``data``), and
the continuity section's bookkeeping on a stand-in predictor."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ldp_core.evaluate import FrozenPredictor, evaluate
from ldp_core.kinematics import motion_positions

from ._synthetic import load_script

report = load_script("reports/realism_report")


@pytest.fixture(scope="module")
def two_trials(data_dir):
    """The first single validation trial and the group validation trial whose people stand
    closest at frame 0 (a recorded formation the artist limit may refuse)."""
    from ldp_core.data import load_trials
    from ldp_core.training.splits import carve_validation

    single = carve_validation(load_trials(data_dir, "single", "train"))[1][0]
    groups = carve_validation(load_trials(data_dir, "group", "train"))[1]

    def closest(trial):
        hips = trial.positions[:, 0, 0, :2]
        d = np.linalg.norm(hips[:, None] - hips[None], axis=-1)
        return d[np.triu_indices(len(hips), 1)].min()

    return {"single": [single], "group": [min(groups, key=closest)]}


@pytest.fixture(scope="module")
def measured(two_trials):
    from ldp_core.predict import ScenePredictor, default_model_dir
    from ldp_core.runtime.predictor import load_predictor

    predictor = ScenePredictor()
    benchmark = load_predictor(default_model_dir())
    return predictor, benchmark, report.measure(predictor, benchmark, two_trials)


@pytest.mark.data
def test_the_columns_score_as_the_evaluation_does(two_trials, measured):
    predictor, benchmark, table = measured
    for scenario, trials in two_trials.items():
        summaries = {c: table[scenario][c]["summary"] for c in report.COLUMNS}
        assert summaries["recording"]["mpjpe"] == 0.0
        assert summaries["recording"]["hip_ade"] == 0.0
        for column, reference in (("frozen", FrozenPredictor()), ("benchmark", benchmark)):
            expected = evaluate(trials, reference)["metrics"]
            for key in ("mpjpe", "hip_ade", "hip_fde", "fse"):
                assert summaries[column][key] == pytest.approx(expected[key], rel=1e-12), column
        # the artist column is the artist scene predicted alone
        alone = predictor.predict(
            report.load_protocol_scene(
                report.trial_scene(trials[0]), report.close_formation(trials[0])
            )
        )
        pos = np.stack([alone.positions(n) for n in alone.names])
        assert pos.shape == trials[0].positions.shape
        np.testing.assert_allclose(pos[:, 0], trials[0].positions[:, 0], atol=1e-3)
        np.testing.assert_array_equal(table[scenario]["_positions"]["artist"][0], pos)
        err = np.linalg.norm(pos[:, 1:] - trials[0].positions[:, 1:], axis=-1).mean()
        assert summaries["artist"]["mpjpe"] == pytest.approx(err)
        assert 0.0 < summaries["artist"]["mpjpe"] < summaries["frozen"]["mpjpe"] * 2
        detail = table[scenario]["artist"]["trials"][0]
        assert len(detail["people"]) == trials[0].num_people
        assert ("group" in detail) == (scenario == "group")


@pytest.mark.data
def test_the_table_and_the_document(two_trials, measured, tmp_path):
    _, _, table = measured
    record = {
        "model_dir": "models/",
        "model_id": "abc",
        "split": "validation",
        "commit": "0000000",
        "date": "today",
        "runtime_s": 1.0,
        "command": ".venv/bin/python scripts/reports/realism_report.py",
        **report.table_record(table, two_trials),
        "extras": {},
        "figures": [],
    }
    rows = {r["row"]: r for r in record["rows"]}
    assert rows["single MPJPE / hipADE (m)"]["values"]["recording"] == "0.000 / 0.000"
    assert rows["single hip travel at the recording's end, mean (m)"]["values"]["frozen"] == (
        "0.000"
    )
    assert rows["group: pushed person ends > 2 cm behind the start"]["values"]["recording"] == (
        "0 / 1"
    )
    for row in record["rows"]:
        assert set(row["values"]) == set(report.COLUMNS)
        assert row["pass"] in (True, False, None)
        assert (row["pass"] is None) == (row["target"] == "")
    text = report.render(record)
    table_lines = [line for line in text.splitlines() if line.startswith("| ")]
    header = "| | recording | artist | benchmark regime | frozen | target | artist |"
    assert header in text
    assert len(table_lines) >= len(record["rows"]) + 2
    assert all(line.count("|") == header.count("|") for line in table_lines[1 : len(rows) + 1])
    path = tmp_path / "before.json"
    path.write_text(json.dumps(record, allow_nan=False))  # strict JSON
    record["compare"] = report.earlier_artist_column(path)
    again = [line for line in report.render(record).splitlines() if line.startswith("| ")]
    assert "| artist before (model abc, commit 0000000) |" in again[0]
    for before, after in zip(table_lines[1 : len(rows) + 1], again[1 : len(rows) + 1], strict=True):
        assert after.count("|") == before.count("|") + 1
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(SystemExit, match="not a report JSON"):
        report.earlier_artist_column(tmp_path / "bad.json")


class StandStill:
    """A stand-in predictor: everybody keeps their placed pose for the whole shot."""

    class _Prediction:
        def __init__(self, scene):
            self.names = scene.names
            self._pos = {
                p.name: np.repeat(motion_positions(p.pose)[:1], scene.frames, axis=0)
                for p in scene.people
            }

        def positions(self, name):
            return self._pos[name]

    def predict_many(self, scenes):
        return [self._Prediction(s) for s in scenes]


class LimbsAmplify(StandStill):
    """Everybody stands still, their limbs (not the hip) placed 2 m further per m of
    their hip's xy: a person moved by 1 mm moves their limbs by 3 mm, their hip by 1."""

    def predict_many(self, scenes):
        out = super().predict_many(scenes)
        for prediction in out:
            for pos in prediction._pos.values():
                pos[:, 1:, :2] += 2.0 * pos[:1, :1, :2]
        return out


def test_continuity_and_bystanders_on_people_who_stand_still():
    result = report.continuity(StandStill())
    assert len(result["changes_m"]) == 5 * 2 + 2
    assert set(result["hip_changes_m"]) == set(result["changes_m"])
    assert result["max_change_m"] == pytest.approx(0.0, abs=1e-12)
    amplified = report.continuity(LimbsAmplify())
    assert amplified["max_change_m"] == pytest.approx(2 * report.CONTINUITY_MOVE_M, rel=1e-6)
    assert max(amplified["hip_changes_m"].values()) == pytest.approx(0.0, abs=1e-9)
    assert result["line"]["travel_m"] == [0.0] * 5 and not result["line"]["front_moves"]
    other = report.push_continuity(StandStill(), ("line4.json",))
    assert set(other["examples/line4.json"]) == {"push ×1.01", "push ×0.99"}
    assert all(v["max_change_m"] == 0.0 for v in other["examples/line4.json"].values())
    still = report.bystanders(StandStill())
    assert set(still["drift_m"]) == {"left 0.6 m", "right 0.9 m", "behind 0.7 m"}
    assert still["max_drift_m"] == 0.0


def test_trial_scene_follows_the_protocol():
    from ._synthetic import synthetic_trial

    trial = synthetic_trial(np.random.default_rng(0), people=2, frames=9)
    scene = report.trial_scene(trial)
    assert scene["frames"] == 9 and scene["fps"] == 60
    (push,) = scene["pushes"]
    assert push == {"person": "p0", "start_frame": 0, "duration_frames": 3,
                    "preset": "medium", "direction_deg": 0.0, "height_m": 1.3}  # fmt: skip
    assert [p["mass_kg"] for p in scene["people"]] == [70.0, 70.0]
    assert scene["people"][1]["pose"] is trial.motions[1]
    long = report.trial_scene(trial, frames=360, direction_deg=90.0)
    assert long["frames"] == 360 and long["pushes"][0]["direction_deg"] == 90.0


@pytest.mark.data
def test_the_splits(data_dir):
    from ldp_core.data import load_trials
    from ldp_core.training.splits import carve_validation

    validation = report.split_trials(data_dir, "validation", None)
    for scenario in ("single", "group"):
        expected = carve_validation(load_trials(data_dir, scenario, "train"))[1]
        assert [t.name for t in validation[scenario]] == [t.name for t in expected]
    final = report.split_trials(data_dir, "eval", "group")
    assert list(final) == ["group"] and {t.split for t in final["group"]} == {"eval"}
