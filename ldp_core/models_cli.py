"""``ldp models {check,manifest}``: verify a model folder, or (re)write its ``ldp.json``.

    ldp models check models/                 # verify only, as loading does
    ldp models manifest models/fraction_25/  # rewrite the manifest from the sidecars

Training writes the manifest itself (``ldp_core.training.export.write_model_set``);
``manifest`` is for a folder whose manifest is from an older format or was lost. Both check
that the networks and their sidecars belong together (one training run, one data hash, one
training configuration; ``ldp_core.runtime.model_set``); ``manifest`` then lists every file
with its SHA-256. The IPM file prefixes, friction μ and physics settings come from the
sidecars where they record them; sidecars written before the sidecars recorded μ (the
shipped models) leave it to the existing ``ldp.json``, whose value is kept and checked
against the sidecars' physics settings. A set that does not belong together is one
``ldp: error:`` line, exit status 2.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .errors import ModelError
from .runtime.ipm_forces import SELF_FORCE, ipm_file
from .runtime.model_set import (
    MANIFEST,
    OPTIONAL_SCENARIOS,
    SCENARIOS,
    read_model_set,
    write_manifest,
)

DEFAULT_PREFIXES = {scenario: f"ipm_{scenario}" for scenario in SCENARIOS}


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Register ``ldp models {check,manifest}`` on the ``ldp`` sub-command list."""
    models = commands.add_parser("models", help="Verify a model folder or rewrite its ldp.json.")
    verbs = models.add_subparsers(dest="models_command", required=True)
    check = verbs.add_parser("check", help="Verify that a model folder's files belong together.")
    check.add_argument(
        "model_dir", help="Model folder holding ldp.json, the .onnx files, sidecars."
    )
    check.set_defaults(run=_check)
    write = verbs.add_parser(
        "manifest", help="(Re)write a model folder's ldp.json from its sidecars, after the checks."
    )
    write.add_argument("model_dir", help="Model folder holding the .onnx files and sidecars.")
    write.set_defaults(run=_manifest)


def previous_settings(model_dir: Path) -> dict:
    """``{scenario: {"prefix", "friction_mu", "physics"}}`` of the existing manifest, with
    the default prefixes and None (= from the sidecars) where it has nothing."""
    fresh = {"friction_mu": None, "physics": None}
    settings = {s: {"prefix": p, **fresh} for s, p in DEFAULT_PREFIXES.items()}
    path = model_dir / MANIFEST
    if not path.is_file():
        return settings
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ModelError(f"cannot read the existing {path}: {exc}") from None
    ipm = old.get("ipm") if isinstance(old, dict) else None
    for scenario in OPTIONAL_SCENARIOS:  # e.g. the artist stage, where its file is there
        if (model_dir / f"{ipm_file(f'ipm_{scenario}', SELF_FORCE)}.onnx").is_file():
            settings[scenario] = {"prefix": f"ipm_{scenario}", **fresh}
    for scenario in settings:
        entry = ipm.get(scenario) if isinstance(ipm, dict) else None
        if isinstance(entry, dict):
            for key in settings[scenario]:
                if entry.get(key) is not None:
                    settings[scenario][key] = entry[key]
    return settings


def _check(args: argparse.Namespace) -> int:
    folder = Path(args.model_dir)
    manifest = read_model_set(folder)
    print(f"{folder / MANIFEST}: {len(manifest['files'])} files of run "
          f"{manifest['run_id']} belong together")  # fmt: skip
    return 0


def _manifest(args: argparse.Namespace) -> int:
    folder = Path(args.model_dir)
    if not folder.is_dir():
        raise ModelError(f"expected a model folder, {folder} is not a folder")
    path = write_manifest(folder, previous_settings(folder))
    manifest = read_model_set(folder)
    print(f"wrote {path}: {len(manifest['files'])} files of run {manifest['run_id']}")
    return 0
