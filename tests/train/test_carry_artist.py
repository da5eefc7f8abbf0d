"""``train_artist --from-set``: the artist stage of one model set carried into another
unchanged (the shipped set's is carried onto the noise-recipe IPM and restoration)."""

import json
import shutil
from pathlib import Path

import pytest

pytest.importorskip("torch")
pytest.importorskip("onnx")

from ldp_core.errors import ModelError  # noqa: E402
from ldp_core.physics.rollout import PhysicsConfig  # noqa: E402
from ldp_core.runtime.model_set import read_model_set, write_manifest  # noqa: E402
from ldp_core.training.export_ipm import carry_artist_stage  # noqa: E402
from ldp_core.training.train_artist import main as train_artist  # noqa: E402

MODELS = Path(__file__).resolve().parents[2] / "models"
pytestmark = pytest.mark.torch


def _set_without_artist(tmp_path: Path) -> Path:
    """The 25 % set (the shipped set's data, another run) in a temporary folder, its artist
    stage (where it has one) taken out of the files and the manifest."""
    out = tmp_path / "dst"
    shutil.copytree(MODELS / "fraction_25", out)
    ipm = read_model_set(out)["ipm"]
    if "artist" in ipm:
        for path in out.glob(f"{ipm['artist']['prefix']}_*"):
            path.unlink()
        write_manifest(out, {k: v for k, v in ipm.items() if k != "artist"})
    return out


def test_the_carried_stage_is_the_source_network_under_the_new_run(tmp_path):
    dst = _set_without_artist(tmp_path)
    assert "artist" not in read_model_set(dst)["ipm"]
    assert train_artist(["--model-dir", str(dst), "--from-set", str(MODELS)]) == 0
    manifest = read_model_set(dst)  # the whole set still checks (hashes, one run id)
    physics = [
        PhysicsConfig(**m["ipm"]["artist"]["physics"]) for m in (manifest, read_model_set(MODELS))
    ]
    assert physics[0] == physics[1]  # the new manifest spells out fields the old one defaulted
    src = json.loads((MODELS / "ipm_artist_self_force.json").read_text())
    new = json.loads((dst / "ipm_artist_self_force.json").read_text())
    assert new["meta"]["run_id"] == manifest["run_id"] != src["meta"]["run_id"]
    assert new["meta"]["presets_N"] == src["meta"]["presets_N"]
    assert new["meta"]["friction_mu"] == pytest.approx(src["meta"]["friction_mu"], rel=1e-6)
    carried = new["meta"]["training_config"]["artist"]["carried_from"]
    assert carried == {"run_id": src["meta"]["run_id"], "sha256": src["sha256"]}
    # the network itself: same weights, so the same ONNX bytes
    assert (dst / "ipm_artist_self_force.onnx").read_bytes() == (
        MODELS / "ipm_artist_self_force.onnx"
    ).read_bytes()


def test_a_source_without_an_artist_stage_is_refused(tmp_path, capsys):
    dst = _set_without_artist(tmp_path)
    source = _set_without_artist(tmp_path / "source")
    with pytest.raises(ModelError, match="no artist stage to carry"):
        carry_artist_stage(source, dst)
    before = (dst / "ldp.json").read_bytes()
    assert train_artist(["--model-dir", str(dst), "--from-set", str(source)]) != 0
    assert "no artist stage" in capsys.readouterr().err
    assert (dst / "ldp.json").read_bytes() == before
