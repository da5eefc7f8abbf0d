"""(Re)write the ``ldp.json`` manifest of an existing model folder from its sidecars.

    python scripts/write_manifest.py models/
    python scripts/write_manifest.py models/fraction_25/ --check   # verify only

Training writes the manifest itself (``ldp_core.training.export.write_model_set``); this
command is for a folder whose manifest is from an older format or was lost. It checks
that the ten networks and their sidecars belong together (one training run, one data
hash, one training configuration; ``ldp_core.runtime.model_set``) and lists every file
with its SHA-256. The IPM file prefixes, friction μ and physics settings come from the
sidecars where they record them; sidecars written before the sidecars recorded μ (the
shipped models) leave it to the existing ``ldp.json``, whose value is kept and checked
against the sidecars' physics settings. With ``--check`` nothing is written: the folder
is verified as loading does. Exit status 2 with one ``write_manifest: error:`` line when
the set does not belong together.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ldp_core.errors import LDPError, ModelError
from ldp_core.runtime.ipm_forces import SELF_FORCE, ipm_file
from ldp_core.runtime.model_set import (
    MANIFEST,
    OPTIONAL_SCENARIOS,
    SCENARIOS,
    read_model_set,
    write_manifest,
)

DEFAULT_PREFIXES = {scenario: f"ipm_{scenario}" for scenario in SCENARIOS}


def previous_settings(model_dir: Path) -> dict:
    """``{scenario: {"prefix", "friction_mu", "physics"}}`` of the existing manifest, with
    the default prefixes and None (= from the sidecars) where it has nothing."""
    settings = {s: {"prefix": p, "friction_mu": None, "physics": None} for s, p in
                DEFAULT_PREFIXES.items()}  # fmt: skip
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
            settings[scenario] = {"prefix": f"ipm_{scenario}", "friction_mu": None,
                                  "physics": None}  # fmt: skip
    for scenario in settings:
        entry = ipm.get(scenario) if isinstance(ipm, dict) else None
        if isinstance(entry, dict):
            for key in settings[scenario]:
                if entry.get(key) is not None:
                    settings[scenario][key] = entry[key]
    return settings


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="write_manifest.py", description=__doc__.split("\n")[0])
    parser.add_argument("model_dir", help="model folder holding the .onnx files and sidecars")
    parser.add_argument("--check", action="store_true", help="verify the folder, write nothing")
    args = parser.parse_args(argv)
    folder = Path(args.model_dir)
    try:
        if args.check:
            manifest = read_model_set(folder)
            print(f"{folder / MANIFEST}: {len(manifest['files'])} files of run "
                  f"{manifest['run_id']} belong together")  # fmt: skip
            return 0
        if not folder.is_dir():
            raise ModelError(f"expected a model folder, {folder} is not a folder")
        path = write_manifest(folder, previous_settings(folder))
    except LDPError as exc:
        print(f"write_manifest: error: {exc}", file=sys.stderr)
        return 2
    manifest = read_model_set(folder)
    print(f"wrote {path}: {len(manifest['files'])} files of run {manifest['run_id']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
