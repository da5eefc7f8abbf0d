"""``ldp train`` never writes into the shipped ``models/`` by default and never
replaces an existing model folder unless asked (issue 16). The training pipeline is a
stand-in here: these tests check the arguments only, and can never train into models/."""

from __future__ import annotations

import dataclasses
import sys
import types
from pathlib import Path

import pytest

from ldp_core.cli import main as ldp

REPO = Path(__file__).resolve().parents[2]


@dataclasses.dataclass
class _Single:
    select_fde_weight: float = 0.0
    input_noise: float = 0.05
    iterations: int = 900
    stop_iteration: int = 440
    average_from: int = 340


@dataclasses.dataclass
class _Config:
    """The parts of ``pipeline.TrainConfig`` the command line sets, with its one check."""

    fraction: float = 1.0
    seed: int = 0
    threads: int = 1
    single: _Single = dataclasses.field(default_factory=_Single)
    single_fit: str = "all"

    def __post_init__(self):
        if self.single_fit == "all" and not self.single.stop_iteration:
            raise ValueError("fitting every training trial needs a stop iteration above 0")

    @classmethod
    def smoke(cls):
        return cls()

    def data_efficiency(self, fraction):
        if fraction >= 1.0:
            return self
        single = dataclasses.replace(self.single, stop_iteration=0, average_from=0)
        return dataclasses.replace(self, single=single, single_fit="carve", fraction=fraction)


@pytest.fixture
def train(monkeypatch):
    """``ldp train ARGS`` (a function) with a stand-in pipeline; ``train.calls`` holds each
    train_all's out and config."""
    calls: list = []
    fake = types.ModuleType("ldp_core.training.pipeline")
    fake.TrainConfig = _Config
    fake.train_all = lambda data, out, config, log=None: calls.append((str(out), config))
    monkeypatch.setitem(sys.modules, "ldp_core.training.pipeline", fake)

    def train(*argv) -> int:
        return ldp(["train", *argv])

    train.calls = calls
    return train


def refused(train, capsys, *argv) -> str:
    """The stderr of ``ldp train ARGS``, which must exit 2 and train nothing."""
    try:
        status = train(*argv)
    except SystemExit as exit_:  # argparse's own errors
        status = exit_.code
    assert status == 2 and train.calls == []
    return capsys.readouterr().err


def test_out_is_required(train, capsys):
    assert "--out" in refused(train, capsys, "--smoke")


def test_the_shipped_models_are_not_replaced_without_overwrite(train, capsys):
    err = refused(train, capsys, "--smoke", "--out", str(REPO / "models"))
    assert "the shipped model set" in err and "--overwrite" in err


def test_an_existing_model_folder_is_not_replaced_without_overwrite(train, capsys, tmp_path):
    (tmp_path / "ldp.json").write_text("{}")
    assert "not empty" in refused(train, capsys, "--smoke", "--out", str(tmp_path))


def test_overwrite_or_a_new_folder_trains(train, tmp_path):
    (tmp_path / "ldp.json").write_text("{}")
    assert train("--smoke", "--out", str(tmp_path), "--overwrite") == 0
    assert train("--smoke", "--out", str(tmp_path / "new")) == 0
    assert [out for out, _ in train.calls] == [str(tmp_path), str(tmp_path / "new")]


def test_options_reach_the_configuration(train, tmp_path):
    argv = ("--out", str(tmp_path / "a"), "--fraction", "0.25", "--seed", "3", "--threads", "4")
    assert train(*argv, "--select-fde-weight", "1") == 0
    config = train.calls[0][1]
    assert (config.fraction, config.seed, config.threads) == (0.25, 3, 4)
    assert config.single.select_fde_weight == 1.0
    assert config.single.input_noise == 0.05  # the recipe's, unless given
    assert train("--out", str(tmp_path / "b"), "--input-noise", "0") == 0
    assert train.calls[1][1].single.input_noise == 0.0


def test_the_single_stage_schedule_reaches_the_configuration(train, tmp_path):
    # The recipe: every training trial, the fixed stop and its weight average.
    assert train("--out", str(tmp_path / "a")) == 0
    config = train.calls[-1][1]
    assert (config.single_fit, config.single.stop_iteration, config.single.average_from) == (
        "all", 440, 340)  # fmt: skip
    # --fraction < 1: the carve and a checkpoint chosen on it (TrainConfig.data_efficiency).
    assert train("--out", str(tmp_path / "b"), "--fraction", "0.25") == 0
    config = train.calls[-1][1]
    assert (config.single_fit, config.single.stop_iteration) == ("carve", 0)
    # A stop of one's own keeps that iteration's weights unless --average-from says so.
    assert train("--out", str(tmp_path / "c"), "--stop-iteration", "500") == 0
    assert (train.calls[-1][1].single.stop_iteration, train.calls[-1][1].single.average_from) == (
        500, 0)  # fmt: skip
    argv = ("--out", str(tmp_path / "d"), "--single-fit", "carve", "--stop-iteration", "0")
    assert train(*argv) == 0
    assert (train.calls[-1][1].single_fit, train.calls[-1][1].single.stop_iteration) == (
        "carve", 0)  # fmt: skip


def test_fitting_every_trial_without_a_stop_is_refused(train, capsys, tmp_path):
    argv = ("--out", str(tmp_path / "a"), "--single-fit", "all", "--stop-iteration", "0")
    err = refused(train, capsys, *argv)
    assert err.startswith("ldp: error:") and "stop iteration" in err and err.count("\n") == 1


@pytest.mark.parametrize(
    ("argv", "named"),
    [(("--fraction", "0"), "--fraction"), (("--fraction", "1.5"), "--fraction"),
     (("--threads", "0"), "--threads"), (("--input-noise", "-0.1"), "--input-noise"),
     (("--input-noise", "nan"), "--input-noise"),
     (("--stop-iteration", "-1"), "--stop-iteration"),
     (("--average-from", "-5"), "--average-from")],
)  # fmt: skip
def test_bad_values_are_refused_with_one_line(train, capsys, tmp_path, argv, named):
    err = refused(train, capsys, "--out", str(tmp_path / "a"), *argv)
    assert err.startswith("ldp: error:") and named in err and err.count("\n") == 1


def test_a_file_as_out_is_refused(train, capsys, tmp_path):
    (tmp_path / "f").write_text("x")
    assert "is not a folder" in refused(train, capsys, "--out", str(tmp_path / "f"))
