"""Model files: a valid ONNX + sidecar loads and runs; every kind of damage is a ModelError.

Needs numpy + onnxruntime; the tiny test network is built with the ``onnx`` helper API
(skipped where ``onnx`` is not installed), so torch is not needed.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import re
from pathlib import Path

import numpy as np
import pytest

from ldp_core.errors import DataError, ModelError
from ldp_core.runtime.model_files import (
    OnnxModel,
    data_hash,
    git_commit,
    tensor_spec,
    write_sidecar,
)

onnx = pytest.importorskip("onnx")
from onnx import TensorProto, helper, numpy_helper  # noqa: E402

WEIGHT = np.array([[1.0, -2.0], [0.5, 3.0], [0.0, 1.0]], dtype=np.float32)  # (3, 2)


def _write_affine(path: Path, input_name: str = "features", width: int = 3) -> Path:
    """y = x @ WEIGHT + 1: x (batch, 3) -> y (batch, 2)."""
    graph = helper.make_graph(
        [
            helper.make_node("MatMul", [input_name, "W"], ["xw"]),
            helper.make_node("Add", ["xw", "one"], ["prediction"]),
        ],
        "affine",
        [helper.make_tensor_value_info(input_name, TensorProto.FLOAT, ["batch", width])],
        [helper.make_tensor_value_info("prediction", TensorProto.FLOAT, ["batch", 2])],
        initializer=[
            numpy_helper.from_array(WEIGHT[:width], "W"),
            numpy_helper.from_array(np.ones(2, np.float32), "one"),
        ],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.save(model, str(path))
    return path


def _make_model(tmp_path: Path) -> Path:
    path = _write_affine(tmp_path / "affine.onnx")
    write_sidecar(
        path,
        [tensor_spec("features", (1, 3))],
        [tensor_spec("prediction", (1, 2))],
        {"mean": [0.0, 1.0], "note": "test"},
    )
    return path


def test_load_and_run(tmp_path):
    path = _make_model(tmp_path)
    model = OnnxModel.load(path)
    assert model.name == "affine"
    assert model.meta == {"mean": [0.0, 1.0], "note": "test"}
    x = np.array([[1.0, 2.0, 3.0], [0.0, -1.0, 0.5]])  # float64 in, cast to float32
    out = model.run({"features": x})
    assert set(out) == {"prediction"}
    np.testing.assert_allclose(out["prediction"], x @ WEIGHT + 1.0, rtol=1e-6)
    sidecar = json.loads(path.with_suffix(".json").read_text())
    assert sidecar["inputs"] == [{"name": "features", "shape": ["batch", 3], "dtype": "float32"}]
    assert sidecar["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert sidecar["format_version"] == 1 and sidecar["file"] == "affine.onnx"
    assert sidecar["git_commit"] == git_commit()
    assert re.fullmatch(r"[0-9a-f]{40}|unknown", sidecar["git_commit"])
    created = dt.datetime.fromisoformat(sidecar["created"])
    assert abs((dt.datetime.now(dt.UTC) - created).total_seconds()) < 300


def test_missing_sidecar(tmp_path):
    path = _make_model(tmp_path)
    path.with_suffix(".json").unlink()
    with pytest.raises(ModelError, match=r"sidecar missing.*affine\.json"):
        OnnxModel.load(path)


def test_missing_onnx(tmp_path):
    path = _make_model(tmp_path)
    path.unlink()
    with pytest.raises(ModelError, match=r"model file missing.*affine\.onnx"):
        OnnxModel.load(path)


def test_tampered_bytes(tmp_path):
    path = _make_model(tmp_path)
    data = bytearray(path.read_bytes())
    data[-5] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ModelError, match=r"affine\.onnx is corrupt or was modified.*sha256"):
        OnnxModel.load(path)


def test_renamed_input(tmp_path):
    """Network input renamed after the sidecar was written (hash updated to match)."""
    path = _make_model(tmp_path)
    _write_affine(path, input_name="pose")
    sidecar = json.loads(path.with_suffix(".json").read_text())
    write_sidecar(path, sidecar["inputs"], sidecar["outputs"], sidecar["meta"])
    with pytest.raises(ModelError, match=r"inputs names \['features'\].*\['pose'\]"):
        OnnxModel.load(path)


def test_wrong_width_and_rank(tmp_path):
    path = _write_affine(tmp_path / "affine.onnx", width=2)
    write_sidecar(path, [tensor_spec("features", (1, 3))], [tensor_spec("prediction", (1, 2))], {})
    with pytest.raises(ModelError, match=r"'features' has shape \['batch', 3\]"):
        OnnxModel.load(path)
    write_sidecar(
        path, [tensor_spec("features", (1, 2, 1))], [tensor_spec("prediction", (1, 2))], {}
    )
    with pytest.raises(ModelError, match=r"'features' has rank 3"):
        OnnxModel.load(path)


def test_corrupt_sidecar_and_bad_run_inputs(tmp_path):
    path = _make_model(tmp_path)
    model = OnnxModel.load(path)
    with pytest.raises(ModelError, match=r"expects inputs \['features'\]"):
        model.run({"x": np.zeros((1, 3))})
    with pytest.raises(ModelError, match=r"'features' expects shape \['batch', 3\]"):
        model.run({"features": np.zeros((1, 4))})
    path.with_suffix(".json").write_text("{not json")
    with pytest.raises(ModelError, match="not readable JSON"):
        OnnxModel.load(path)


def test_data_hash(tmp_path):
    with pytest.raises(DataError, match="MANIFEST.sha256"):
        data_hash(tmp_path)
    (tmp_path / "MANIFEST.sha256").write_text("abc  a.bvh\n")
    assert data_hash(tmp_path) == hashlib.sha256(b"abc  a.bvh\n").hexdigest()
    (tmp_path / "MANIFEST.sha256").write_text("abd  a.bvh\n")
    assert data_hash(tmp_path) == hashlib.sha256(b"abd  a.bvh\n").hexdigest()
