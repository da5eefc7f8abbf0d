"""Self-describing ONNX model files: ``<name>.onnx`` + sidecar ``<name>.json``.

The sidecar states what the network takes and returns, how it was made and a SHA-256 of
the ``.onnx`` bytes. ``OnnxModel.load`` checks all of it before the network is used, so a
missing, corrupt, tampered or mismatched file fails once, at the boundary, with a
``ModelError`` naming the file and what was expected versus found.

Sidecar layout (``format_version`` 1)::

    {"format_version": 1, "name": str, "file": "<name>.onnx", "sha256": hex,
     "inputs":  [{"name": str, "shape": ["batch", int, ...], "dtype": "float32"}, ...],
     "outputs": [...same...], "meta": {...free-form, e.g. normalisation statistics...},
     "git_commit": str, "created": ISO-8601 UTC, "producer": str}

The first axis of every input and output is the batch axis ``"batch"``. numpy and
onnxruntime only: this module is imported by the Blender add-on.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..errors import DataError, ModelError
from ..provenance import git_commit

FORMAT_VERSION = 1
BATCH_AXIS = "batch"
_REQUIRED_KEYS = ("format_version", "name", "sha256", "inputs", "outputs", "meta")


def sha256_file(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def data_hash(data_dir: str | os.PathLike) -> str:
    """Hex SHA-256 of the data folder's ``MANIFEST.sha256`` (identifies the data a model saw)."""
    manifest = Path(data_dir) / "MANIFEST.sha256"
    if not manifest.is_file():
        raise DataError(f"cannot hash the data folder: {manifest} is missing")
    return sha256_file(manifest)


def with_sidecars(onnx_names) -> list[str]:
    """File names of networks and their sidecars: ``a.onnx`` → ``a.onnx``, ``a.json``."""
    return [f for name in onnx_names for f in (name, name[: -len(".onnx")] + ".json")]


def tensor_spec(name: str, shape: Sequence[int | str], dtype: str = "float32") -> dict:
    """One input/output entry of a sidecar; the first axis is always ``"batch"``."""
    dims = [BATCH_AXIS, *[int(d) if not isinstance(d, str) else d for d in list(shape)[1:]]]
    return {"name": name, "shape": dims, "dtype": dtype}


def write_sidecar(
    onnx_path: str | os.PathLike,
    inputs: Sequence[Mapping],
    outputs: Sequence[Mapping],
    meta: Mapping,
    producer: str = "ldp-push",
) -> Path:
    """Write ``<onnx_path>.json`` describing an existing ``.onnx`` file; returns its path.

    inputs/outputs: entries made by :func:`tensor_spec`; meta: JSON-serialisable dict.
    """
    onnx_path = Path(onnx_path)
    sidecar = {
        "format_version": FORMAT_VERSION,
        "name": onnx_path.stem,
        "file": onnx_path.name,
        "sha256": sha256_file(onnx_path),
        "inputs": [dict(s) for s in inputs],
        "outputs": [dict(s) for s in outputs],
        "meta": dict(meta),
        "git_commit": git_commit(),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "producer": producer,
    }
    path = onnx_path.with_suffix(".json")
    path.write_text(json.dumps(sidecar, indent=1, sort_keys=False) + "\n", encoding="utf-8")
    return path


def read_sidecar(onnx_path: str | os.PathLike) -> dict:
    """The checked sidecar dict of ``onnx_path`` (both files must exist; ``ModelError``)."""
    onnx_path = Path(onnx_path)
    path = onnx_path.with_suffix(".json")
    if not onnx_path.is_file():
        raise ModelError(f"model file missing: expected {onnx_path}, found no such file")
    if not path.is_file():
        raise ModelError(
            f"model sidecar missing: expected {path} next to {onnx_path.name}, found no such file"
        )
    try:
        sidecar = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ModelError(f"model sidecar {path} is not readable JSON: {exc}") from None
    missing = [k for k in _REQUIRED_KEYS if not isinstance(sidecar, dict) or k not in sidecar]
    if missing:
        raise ModelError(
            f"model sidecar {path}: expected keys {list(_REQUIRED_KEYS)}, missing {missing}"
        )
    if not isinstance(sidecar["meta"], dict):
        raise ModelError(f"model sidecar {path}: expected 'meta' to be an object")
    if sidecar["format_version"] != FORMAT_VERSION:
        raise ModelError(
            f"model sidecar {path}: expected format_version {FORMAT_VERSION}, "
            f"found {sidecar['format_version']!r}"
        )
    return sidecar


def _session(path: Path):
    import onnxruntime as ort

    options = ort.SessionOptions()
    # One thread each and sequential execution: results do not depend on the machine's load.
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.log_severity_level = 3
    try:
        return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own, unexported exception types
        raise ModelError(f"model file {path} cannot be loaded by onnxruntime: {exc}") from None


def _check_io(path: Path, kind: str, expected: list[dict], found) -> None:
    exp_names = [e["name"] for e in expected]
    got_names = [f.name for f in found]
    if exp_names != got_names:
        raise ModelError(
            f"model {path.name}: sidecar {kind} names {exp_names} do not match the network's "
            f"{got_names}"
        )
    for e, f in zip(expected, found, strict=True):
        if len(e["shape"]) != len(f.shape):
            raise ModelError(
                f"model {path.name}: {kind[:-1]} '{e['name']}' has rank {len(e['shape'])} "
                f"(shape {e['shape']}) in the sidecar but rank {len(f.shape)} "
                f"(shape {f.shape}) in the network"
            )
        for want, have in zip(e["shape"][1:], f.shape[1:], strict=True):
            if isinstance(want, int) and isinstance(have, int) and want != have:
                raise ModelError(
                    f"model {path.name}: {kind[:-1]} '{e['name']}' has shape {e['shape']} in "
                    f"the sidecar but {f.shape} in the network"
                )


class OnnxModel:
    """A validated ONNX network with its sidecar. Use :meth:`load`, then :meth:`run`."""

    def __init__(self, path: Path, sidecar: dict, session) -> None:
        self.path = path
        self.sidecar = sidecar
        self._session = session

    @classmethod
    def load(cls, path: str | os.PathLike) -> OnnxModel:
        """Load ``path`` (``.onnx``; its ``.json`` sidecar must lie beside it) after checking
        that both exist, the SHA-256 matches and the network's inputs/outputs (names, order,
        ranks, fixed sizes) are the ones the sidecar states. Raises ``ModelError``."""
        path = Path(path)
        if path.suffix != ".onnx":
            path = path.with_suffix(".onnx")
        sidecar = read_sidecar(path)
        found = sha256_file(path)
        if found != sidecar["sha256"]:
            raise ModelError(
                f"model file {path} is corrupt or was modified: sidecar expects sha256 "
                f"{sidecar['sha256']}, the file has {found}"
            )
        session = _session(path)
        _check_io(path, "inputs", sidecar["inputs"], session.get_inputs())
        _check_io(path, "outputs", sidecar["outputs"], session.get_outputs())
        return cls(path, sidecar, session)

    @property
    def name(self) -> str:
        return str(self.sidecar["name"])

    @property
    def meta(self) -> dict:
        return self.sidecar["meta"]

    @property
    def input_names(self) -> list[str]:
        return [e["name"] for e in self.sidecar["inputs"]]

    @property
    def output_names(self) -> list[str]:
        return [e["name"] for e in self.sidecar["outputs"]]

    def run(self, inputs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Run the network: ``{input name: (batch, ...) array}`` → ``{output name: array}``.

        Inputs are cast to float32; names and non-batch sizes are checked against the
        sidecar (``ModelError`` on a mismatch).
        """
        if sorted(inputs) != sorted(self.input_names):
            raise ModelError(
                f"model {self.path.name} expects inputs {self.input_names}, got {sorted(inputs)}"
            )
        feed = {}
        for spec in self.sidecar["inputs"]:
            arr = np.ascontiguousarray(inputs[spec["name"]], dtype=np.float32)
            want = spec["shape"]
            ok = arr.ndim == len(want) and all(
                not isinstance(w, int) or w == a
                for w, a in zip(want[1:], arr.shape[1:], strict=False)
            )
            if not ok:
                raise ModelError(
                    f"model {self.path.name}: input '{spec['name']}' expects shape {want}, "
                    f"got {arr.shape}"
                )
            feed[spec["name"]] = arr
        values = self._session.run(self.output_names, feed)
        return dict(zip(self.output_names, values, strict=True))

    def __repr__(self) -> str:
        return f"OnnxModel({self.path}, inputs={self.input_names}, outputs={self.output_names})"
