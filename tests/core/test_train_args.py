"""``scripts/train.py`` never writes into the shipped ``models/`` by default and never
replaces an existing model folder unless asked (issue 16). The training pipeline is a
stand-in here: these tests check the arguments only, and can never train into models/."""

from __future__ import annotations

import dataclasses
import sys
import types
from pathlib import Path

import pytest

from ._synthetic import load_script

REPO = Path(__file__).resolve().parents[2]


@dataclasses.dataclass
class _Single:
    select_fde_weight: float = 0.0


@dataclasses.dataclass
class _Config:
    fraction: float = 1.0
    seed: int = 0
    threads: int = 1
    single: _Single = dataclasses.field(default_factory=_Single)

    @classmethod
    def smoke(cls):
        return cls()


@pytest.fixture
def train(monkeypatch):
    """``scripts/train.py`` with a stand-in pipeline; ``calls`` holds each train_all's out."""
    calls: list = []
    fake = types.ModuleType("ldp_core.training.pipeline")
    fake.TrainConfig = _Config
    fake.train_all = lambda data, out, config, log=None: calls.append(str(out))
    monkeypatch.setitem(sys.modules, "ldp_core.training.pipeline", fake)
    module = load_script("train")
    module.calls = calls
    return module


def refused(train, capsys, *argv) -> str:
    with pytest.raises(SystemExit) as exit_:
        train.main(list(argv))
    assert exit_.value.code == 2 and train.calls == []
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
    assert train.main(["--smoke", "--out", str(tmp_path), "--overwrite"]) == 0
    assert train.main(["--smoke", "--out", str(tmp_path / "new")]) == 0
    assert train.calls == [str(tmp_path), str(tmp_path / "new")]
