"""Export the learned IPM forces to ONNX (names match ``ldp_core.runtime.ipm_forces``) and
write the model set's manifest ``ldp.json`` (``ldp_core.runtime.model_set``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path

import torch
from torch import nn

from ..errors import ModelError
from ..physics.rollout import PhysicsConfig
from ..physics.self_frame import balance_inputs
from ..runtime.ipm_forces import INTERACTION, ROD_LENGTH, SELF_FORCE, ipm_file
from ..runtime.model_files import read_sidecar
from ..runtime.model_set import write_manifest
from ..runtime.restoration import MODEL_FILES
from .export import export_onnx
from .ipm_model import ArtistNets, IPMNets


class _Single(nn.Module):
    def __init__(self, module: nn.Module):
        super().__init__()
        self.module = module

    def forward(self, features):
        return self.module(features)


def export_ipm(nets: IPMNets, out_dir: Path, meta: dict, prefix: str = "ipm") -> list[Path]:
    """Write the three IPM networks as ``<prefix>_*.onnx`` + sidecars; returns the paths.

    Every sidecar's meta is ``meta`` plus the set's learned friction μ (``friction_mu``,
    N·s/m), which ``ldp.json`` must repeat.
    """
    nets = nets.float().eval()
    meta = {**meta, "friction_mu": float(nets.mu().detach())}
    hidden = nets.config.lstm_hidden
    b = 3
    paths = [
        export_onnx(
            nets.self_force,
            {
                "features": torch.zeros(b, 7),
                "h": torch.zeros(b, hidden),
                "c": torch.zeros(b, hidden),
            },
            ["force", "h_next", "c_next"],
            out_dir / f"{ipm_file(prefix, SELF_FORCE)}.onnx",
            {**meta, "lstm_hidden": hidden, "description": "LSTM self-force, one step (SI in/out)"},
        ),
        export_onnx(
            _Single(nets.rod),
            {"features": torch.zeros(b, 13)},
            ["delta"],
            out_dir / f"{ipm_file(prefix, ROD_LENGTH)}.onnx",
            {**meta, "description": "rod-length change per frame (m)"},
        ),
        export_onnx(
            _Single(nets.interaction),
            {"features": torch.zeros(b, 10)},
            ["force"],
            out_dir / f"{ipm_file(prefix, INTERACTION)}.onnx",
            {**meta, "description": "interaction correction force on person n from j"},
        ),
    ]
    return paths


def export_model_set(
    out_dir: Path, ipm_sets: Mapping[str, tuple[IPMNets, PhysicsConfig]], meta: dict
) -> Path:
    """Export each scenario's IPM networks as ``ipm_<scenario>_*`` and write ``ldp.json``.

    ipm_sets: ``{"single" | "group": (trained nets, physics settings it was trained
    with)}``; meta: the training facts for every sidecar (``training_config`` with each
    scenario's ``physics``, ``data_hash``, ...). The restoration networks must already be
    in ``out_dir``: their ``run_id`` becomes the run id of the IPM sidecars and of the set.
    Returns the manifest path; ``ModelError`` if the files do not belong together.
    """
    out_dir = Path(out_dir)
    run_id = read_sidecar(out_dir / MODEL_FILES["lower_decoder"])["meta"].get("run_id")
    if not run_id:
        raise ModelError(f"{out_dir / MODEL_FILES['lower_decoder']} records no run_id")
    ipm = {}
    for scenario, (nets, physics) in ipm_sets.items():
        prefix = f"ipm_{scenario}"
        paths = export_ipm(nets, out_dir, {**meta, "run_id": run_id}, prefix)
        mu = read_sidecar(paths[0])["meta"]["friction_mu"]
        ipm[scenario] = {"prefix": prefix, "friction_mu": mu, "physics": asdict(physics)}
    return write_manifest(out_dir, ipm)


def export_artist(nets: ArtistNets, out_dir: Path, meta: dict, prefix: str = "ipm_artist") -> Path:
    """Write the artist self-force as ``<prefix>_self_force.onnx`` + sidecar; its meta is
    ``meta`` plus μ (``friction_mu``), the preset force levels (``presets_N``) and the LSTM
    width. Returns the path."""
    nets = nets.float().eval()
    hidden = nets.self_force.hidden
    features = nets.self_force.features
    meta = {
        **meta,
        "friction_mu": float(nets.mu().detach()),
        "presets_N": {k: round(v, 3) for k, v in nets.presets().items()},
        "lstm_hidden": hidden,
        "description": "artist self-force, one LSTM step in the balance frame "
        f"(physics.self_frame: {features} features in, 6 outputs)",
    }
    b = 3
    inputs = {
        "features": torch.zeros(b, features),
        "h": torch.zeros(b, hidden),
        "c": torch.zeros(b, hidden),
    }
    return export_onnx(
        nets.self_force, inputs, ["force", "h_next", "c_next"],
        out_dir / f"{ipm_file(prefix, SELF_FORCE)}.onnx", meta,
    )  # fmt: skip


def add_artist_stage(model_dir: Path, nets: ArtistNets, config: dict, physics: PhysicsConfig,
                     prefix: str = "ipm_artist") -> Path:  # fmt: skip
    """Export the artist self-force into an existing model set and rewrite its manifest.

    The sidecar records the set's run id, data hash and training configuration (from the
    single-person self-force's sidecar) with this stage's own settings under ``artist``
    (``config``, its ``physics`` included), so the set stays one checked whole. Returns the
    manifest path."""
    import json

    from ..runtime.model_set import read_model_set

    model_dir = Path(model_dir)
    manifest = read_model_set(model_dir)
    ipm = {k: v for k, v in manifest["ipm"].items() if k != "artist"}
    reference = read_sidecar(model_dir / f"{ipm_file(ipm['single']['prefix'], SELF_FORCE)}.onnx")
    base = reference["meta"]
    training = dict(base.get("training_config") or {})
    training["artist"] = {**config, "physics": asdict(physics)}
    meta = {
        "run_id": base["run_id"],
        "data_hash": base["data_hash"],
        "training_config": json.loads(json.dumps(training, default=str)),
    }
    export_artist(nets, model_dir, meta, prefix)
    ipm["artist"] = {"prefix": prefix, "friction_mu": None, "physics": asdict(physics)}
    return write_manifest(model_dir, ipm)


def carry_artist_stage(source: Path, model_dir: Path, prefix: str = "ipm_artist") -> Path:
    """Add the artist stage of the model set ``source`` to the set ``model_dir``, unchanged:
    its LSTM weights (read from the ONNX file), μ and preset levels (its sidecar) are loaded
    into ``ArtistNets`` and exported with ``add_artist_stage``, so the sidecar takes this
    set's run id and data hash and records ``carried_from`` (the source's run id and the
    file's SHA-256). The artist stage does not depend on the IPM or restoration stages
    (``train_artist``). Raises ``ModelError`` for another data hash or when the exported
    network's outputs differ from the source's (max |Δ| > 1e-5 on 256 random inputs).
    Returns the manifest path."""
    import math

    import numpy as np
    import onnx
    from onnx import numpy_helper

    from ..runtime.model_files import OnnxModel
    from ..runtime.model_set import read_model_set

    source, model_dir = Path(source), Path(model_dir)
    src_manifest = read_model_set(source)
    if "artist" not in src_manifest["ipm"]:
        raise ModelError(f"{source}: the model set has no artist stage to carry")
    if src_manifest["data_hash"] != read_model_set(model_dir)["data_hash"]:
        raise ModelError(f"{source} and {model_dir} were trained on different data (data_hash)")
    src_prefix = src_manifest["ipm"]["artist"]["prefix"]
    onnx_path = source / f"{ipm_file(src_prefix, SELF_FORCE)}.onnx"
    source_model = OnnxModel.load(onnx_path)  # hash and inputs/outputs checked
    sidecar, meta = source_model.sidecar, source_model.meta
    weights = {
        i.name: numpy_helper.to_array(i) for i in onnx.load(str(onnx_path)).graph.initializer
    }
    hidden = int(meta["lstm_hidden"])
    physics = PhysicsConfig(**src_manifest["ipm"]["artist"]["physics"])
    nets = ArtistNets(hidden, features=balance_inputs(physics))
    state = nets.state_dict()
    for name in state:
        if name.startswith("self_force."):
            state[name] = torch.as_tensor(weights[name.removeprefix("self_force.")].copy())
    state["log_mu"] = torch.tensor(math.log(meta["friction_mu"]))
    presets = [meta["presets_N"][label] for label in nets.presets()]
    state["log_preset"] = torch.log(torch.tensor(presets, dtype=torch.float32))
    nets.load_state_dict(state)
    settings = dict((meta.get("training_config") or {}).get("artist") or {})
    settings.pop("physics", None)
    settings["carried_from"] = {"run_id": meta.get("run_id"), "sha256": sidecar["sha256"]}
    manifest = add_artist_stage(model_dir, nets, settings, physics, prefix)

    rng = np.random.default_rng(0)
    width = nets.self_force.features
    feeds = {"features": rng.normal(size=(256, width)), "h": rng.normal(size=(256, hidden)),
             "c": rng.normal(size=(256, hidden))}  # fmt: skip
    carried = OnnxModel.load(model_dir / f"{ipm_file(prefix, SELF_FORCE)}.onnx").run(feeds)
    worst = max(float(np.abs(v - carried[k]).max()) for k, v in source_model.run(feeds).items())
    if worst > 1e-5:
        raise ModelError(f"carrying the artist stage changed its outputs (max |Δ| {worst:.2e})")
    return manifest
