"""The model set manifest ``ldp.json``: the shipped sets verify, every kind of mixing or
editing is refused with a ModelError naming the file (numpy + onnxruntime only)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from ldp_core.cli import main as ldp
from ldp_core.errors import ModelError
from ldp_core.runtime.model_set import (
    MANIFEST,
    manifest_digest,
    read_model_set,
    set_networks,
    write_manifest,
)
from ldp_core.runtime.predictor import load_predictor, read_manifest

REPO_ROOT = Path(__file__).resolve().parents[2]
MODELS = REPO_ROOT / "models"
MODELS_25 = MODELS / "fraction_25"


def manifest_command(folder) -> int:
    """``ldp models manifest FOLDER``: its exit status."""
    return ldp(["models", "manifest", str(folder)])


def check_command(folder) -> int:
    """``ldp models check FOLDER``: its exit status."""
    return ldp(["models", "check", str(folder)])


def _copy_set(source: Path, target: Path) -> Path:
    target.mkdir(parents=True)
    for path in source.iterdir():
        if path.is_file():
            shutil.copy2(path, target / path.name)
    return target


@pytest.fixture
def models(tmp_path) -> Path:
    """A private copy of the shipped model folder (top-level files only)."""
    return _copy_set(MODELS, tmp_path / "models")


def _manifest(folder: Path) -> dict:
    return json.loads((folder / MANIFEST).read_text())


def _save(folder: Path, manifest: dict, reseal: bool) -> None:
    if reseal:
        manifest["manifest_sha256"] = manifest_digest(manifest)
    (folder / MANIFEST).write_text(json.dumps(manifest, indent=2))


def _edit_sidecar(path: Path, edit) -> None:
    sidecar = json.loads(path.read_text())
    edit(sidecar["meta"])
    path.write_text(json.dumps(sidecar, indent=1))


#: networks per shipped set: ten, plus the artist stage's self-force (both sets are written
#: by ``ldp train``, which trains the artist stage too; the 25 % set's is unused)
SHIPPED = [(MODELS, 11), (MODELS_25, 11)]


@pytest.mark.parametrize(("folder", "count"), SHIPPED, ids=["models", "fraction_25"])
def test_shipped_sets_verify_and_list_every_file(folder, count):
    manifest = read_manifest(folder)
    networks = set_networks(manifest["ipm"])
    assert len(networks) == count
    expected = sorted([*networks, *(n.replace(".onnx", ".json") for n in networks)])
    assert sorted(manifest["files"]) == expected
    sidecar = json.loads((folder / "restore_lower_decoder.json").read_text())
    assert manifest["run_id"] == sidecar["meta"]["run_id"]
    assert manifest["data_hash"] == sidecar["meta"]["data_hash"]


@pytest.mark.parametrize(("folder", "count"), SHIPPED, ids=["models", "fraction_25"])
def test_committed_manifest_is_the_output_of_write_manifest(folder, count, tmp_path, capsys):
    copy = _copy_set(folder, tmp_path / "set")
    assert manifest_command(copy) == 0
    assert (copy / MANIFEST).read_text() == (folder / MANIFEST).read_text()
    assert f"{2 * count} files of run" in capsys.readouterr().out


def test_edited_friction_is_refused(models):
    manifest = _manifest(models)
    manifest["ipm"]["single"]["friction_mu"] = 0.0
    _save(models, manifest, reseal=False)
    with pytest.raises(ModelError, match=r"ldp\.json was changed after it was written"):
        read_model_set(models)
    with pytest.raises(ModelError, match="friction_mu"):
        load_predictor(models)


def test_resealed_friction_edit_is_refused_where_sidecars_record_mu(models):
    """Sets exported by training record μ in the IPM sidecars; the manifest must agree."""
    mu = _manifest(models)["ipm"]["group"]["friction_mu"]
    for part in ("self_force", "rod_length", "interaction"):
        _edit_sidecar(models / f"ipm_group_{part}.json", lambda m: m.update(friction_mu=mu))
    ipm = {s: {"prefix": f"ipm_{s}", "friction_mu": None, "physics": None} for s in ("group",)}
    ipm["single"] = _manifest(models)["ipm"]["single"]
    write_manifest(models, ipm)
    assert read_model_set(models)["ipm"]["group"]["friction_mu"] == mu
    manifest = _manifest(models)
    manifest["ipm"]["group"]["friction_mu"] = 0.0
    _save(models, manifest, reseal=True)
    with pytest.raises(ModelError, match=r"ipm_group_\w+\.onnx: group friction_mu 0\.0"):
        read_model_set(models)


def test_resealed_physics_edit_is_refused(models):
    manifest = _manifest(models)
    manifest["ipm"]["single"]["physics"]["keep_friction_in_window"] = True
    _save(models, manifest, reseal=True)
    with pytest.raises(
        ModelError, match=r"does not match .*ipm_single_\w+\.onnx: single\.physics\.keep_friction"
    ):
        read_model_set(models)
    manifest["ipm"]["single"]["physics"]["no_such_switch"] = True
    _save(models, manifest, reseal=True)
    with pytest.raises(ModelError, match="no_such_switch"):
        read_model_set(models)


def test_network_from_another_run_is_refused(models, capsys):
    for suffix in (".onnx", ".json"):
        shutil.copy2(MODELS_25 / f"ipm_group_self_force{suffix}", models)
    with pytest.raises(ModelError, match=r"ipm_group_self_force\.json does not belong"):
        read_model_set(models)
    # Rewriting the manifest does not launder the mixed set.
    assert manifest_command(models) == 2
    err = capsys.readouterr().err
    assert err.startswith("ldp: error:") and "ipm_group_self_force.onnx" in err
    # the 25 % set is another run and another configuration; either difference is named
    assert "config.fraction: 1.0 vs 0.25" in err or "(run_id) than the rest of the set" in err


def test_restoration_network_from_another_run_is_refused(models, capsys):
    for suffix in (".onnx", ".json"):
        shutil.copy2(MODELS_25 / f"restore_upper_sampler{suffix}", models)
    with pytest.raises(ModelError, match=r"restore_upper_sampler\.json does not belong"):
        load_predictor(models)
    assert manifest_command(models) == 2
    err = capsys.readouterr().err
    assert "restore_upper_sampler.onnx comes from another training run (run_id)" in err


def test_file_missing_from_the_list_or_from_disk(models):
    manifest = _manifest(models)
    del manifest["files"]["ipm_single_rod_length.onnx"]
    _save(models, manifest, reseal=True)
    with pytest.raises(ModelError, match=r"ipm_single_rod_length\.onnx is part of the set but not"):
        read_model_set(models)
    write_manifest(models, _manifest(models)["ipm"])
    (models / "restore_lower_sampler.json").unlink()
    with pytest.raises(ModelError, match=r"restore_lower_sampler\.json is listed .* but missing"):
        read_model_set(models)


def test_edited_sidecar_is_refused(models, capsys):
    _edit_sidecar(models / "ipm_single_interaction.json", lambda m: m.update(data_hash="0" * 64))
    with pytest.raises(ModelError, match=r"ipm_single_interaction\.json does not belong"):
        read_model_set(models)
    assert manifest_command(models) == 2
    assert "ipm_single_interaction.onnx comes from another data (data_hash)" in (
        capsys.readouterr().err
    )


def test_folder_problems_are_named_precisely(models, tmp_path):
    with pytest.raises(ModelError, match=r"got the file .*ldp\.json \(give its folder"):
        load_predictor(models / MANIFEST)
    with pytest.raises(ModelError, match=r"model folder .*nowhere does not exist"):
        load_predictor(tmp_path / "nowhere")
    with pytest.raises(ModelError, match=r"empty is not an LDP model folder: it has no ldp\.json"):
        (tmp_path / "empty").mkdir()
        load_predictor(tmp_path / "empty")
    manifest = _manifest(models)
    manifest["format_version"] = 2
    _save(models, manifest, reseal=False)
    with pytest.raises(ModelError, match=r"format_version 3, found 2.*ldp models manifest"):
        read_model_set(models)
    (models / MANIFEST).write_text("{not json")
    with pytest.raises(ModelError, match="not valid JSON"):
        read_model_set(models)


def test_check_mode_reports_without_writing(models, capsys):
    before = (models / MANIFEST).read_bytes()
    assert check_command(models) == 0
    assert "belong together" in capsys.readouterr().out
    assert (models / MANIFEST).read_bytes() == before
    (models / MANIFEST).unlink()
    assert check_command(models) == 2
    assert "has no ldp.json" in capsys.readouterr().err


def test_load_predictor_can_take_another_set_s_restoration():
    """The studies score other restoration networks with a set's IPM (``restoration=``)."""
    own = load_predictor(MODELS, foot_contact=False)
    mixed = load_predictor(MODELS, foot_contact=False, restoration=MODELS_25)
    assert mixed.restorer.models["lower_decoder"].path.parent == MODELS_25
    assert own.restorer.models["lower_decoder"].path.parent == MODELS
    assert mixed.manifest == own.manifest  # the IPM and the manifest stay the set's own
