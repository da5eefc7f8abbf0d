"""The model set of one training run: ``ldp.json``, the manifest of a model folder.

A model folder holds ten or eleven networks, each ``<name>.onnx`` + ``<name>.json``
sidecar (``model_files``): three IPM networks per dataset scenario (file prefix per
scenario, e.g. ``ipm_single_*``, ``ipm_group_*``; ``ipm_forces``), optionally the artist
self-force ``ipm_artist_self_force`` (the learned reaction of artist scenes, trained by
``training.train_artist``, with the force level of each push preset) and the four
restoration networks (``restoration.MODEL_FILES``). ``ldp.json`` binds them into one set
(``format_version`` 3)::

    {"format_version": 3, "run_id": str, "git_commit": str, "data_hash": hex,
     "initial_velocity": "zero",
     "ipm": {"single" | "group": {"prefix": str, "friction_mu": float (N·s/m),
                                  "physics": {PhysicsConfig fields}},
             "artist": {... the same, "presets_N": {"weak" | "medium" | "strong": N}}},
     "files": {"<file name>": "<sha256 hex>", ...},  # every .onnx and .json of the set
     "manifest_sha256": hex}  # SHA-256 of the canonical JSON of every other key

``read_model_set`` refuses (``ModelError`` naming the file) a folder whose parts do not
belong together: a manifest edited after it was written (its own digest), a file of the
set that is missing, not listed or whose bytes differ from the listed SHA-256, a sidecar
from another training run (``run_id``), other data (``data_hash``) or another training
configuration, and physics settings or friction μ in the manifest that differ from what
the IPM sidecars record. ``write_manifest`` (re)writes ``ldp.json`` from the sidecars
after the same checks; training calls it, ``ldp models manifest`` runs it on an
existing folder. numpy-free; no torch.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections import Counter
from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path

from ..errors import ModelError
from ..fileio import write_atomic
from ..physics.rollout import PhysicsConfig
from .ipm_forces import INTERACTION, ROD_LENGTH, SELF_FORCE, ipm_file
from .model_files import read_sidecar, sha256_file, with_sidecars
from .restoration import MODEL_FILES

MANIFEST = "ldp.json"
MANIFEST_VERSION = 3
SCENARIOS = ("single", "group")
#: Scenarios a set may have besides ``SCENARIOS`` (older sets have none).
OPTIONAL_SCENARIOS = ("artist",)
IPM_PARTS = (SELF_FORCE, ROD_LENGTH, INTERACTION)
#: The networks of each scenario: the artist set is its self-force alone (it gives the
#: rod change too, and artist scenes use no learned interaction).
SCENARIO_PARTS = {"single": IPM_PARTS, "group": IPM_PARTS, "artist": (SELF_FORCE,)}
PRESET_LABELS = ("weak", "medium", "strong")
_KEYS = ("run_id", "git_commit", "data_hash", "initial_velocity", "ipm", "files")
_REWRITE = "rewrite it with `ldp models manifest {folder}` if the set is right"


def manifest_digest(manifest: Mapping) -> str:
    """SHA-256 of the canonical JSON (sorted keys, no spaces) of all keys but the digest."""
    body = {k: v for k, v in manifest.items() if k != "manifest_sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def set_scenarios(ipm: Mapping) -> tuple[str, ...]:
    """The IPM scenarios of a set: ``SCENARIOS`` and the optional ones it has."""
    extra = tuple(s for s in OPTIONAL_SCENARIOS if isinstance(ipm, Mapping) and s in ipm)
    return SCENARIOS + extra


def set_networks(ipm: Mapping) -> dict[str, str]:
    """``{.onnx file name: role}`` of every network of a set whose IPM prefixes are ``ipm``
    (``{scenario: {"prefix": ...}}``); role is ``"<scenario> <part>"`` or a restoration role."""
    out = {}
    for scenario in set_scenarios(ipm):
        for part in SCENARIO_PARTS[scenario]:
            out[f"{ipm_file(ipm[scenario]['prefix'], part)}.onnx"] = f"{scenario} {part}"
    out.update({name: role for role, name in MODEL_FILES.items()})
    return out


def model_dir_problem(model_dir: str | os.PathLike) -> str | None:
    """Why ``model_dir`` is not a model folder (missing, a file, no manifest), or None."""
    path = Path(model_dir)
    if path.is_file():
        hint = f" (give its folder {path.parent})" if path.name == MANIFEST else ""
        return f"expected a model folder, got the file {path}{hint}"
    if not path.exists():
        return f"model folder {path} does not exist"
    if not path.is_dir():
        return f"expected a model folder, {path} is not a folder"
    if not (path / MANIFEST).is_file():
        return (
            f"{path} is not an LDP model folder: it has no {MANIFEST} "
            f"(train one with `ldp train` or copy models/)"
        )
    return None


def read_model_set(model_dir: str | os.PathLike) -> dict:
    """Read ``<model_dir>/ldp.json`` and verify the whole set (see the module docstring).

    Returns the manifest dict. Raises ``ModelError`` naming the file that does not belong.
    Reads every file of the set once (about 11 MB for the shipped model).
    """
    problem = model_dir_problem(model_dir)
    if problem is not None:
        raise ModelError(problem)
    folder = Path(model_dir)
    path = folder / MANIFEST
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ModelError(f"{path} is not valid JSON: {exc}") from None
    if not isinstance(manifest, dict) or manifest.get("format_version") != MANIFEST_VERSION:
        found = manifest.get("format_version") if isinstance(manifest, dict) else manifest
        raise ModelError(
            f"{path}: expected format_version {MANIFEST_VERSION}, found {found!r}; "
            + _REWRITE.format(folder=folder)
        )
    missing = [k for k in (*_KEYS, "manifest_sha256") if k not in manifest]
    if missing:
        raise ModelError(f"{path}: missing keys {missing}")
    if manifest["manifest_sha256"] != manifest_digest(manifest):
        raise ModelError(
            f"{path} was changed after it was written: its content no longer matches its "
            f"manifest_sha256 (an edited friction_mu, physics setting or file list?); "
            + _REWRITE.format(folder=folder)
        )
    _check_ipm_settings(path, manifest["ipm"])
    listed = manifest["files"]
    if not isinstance(listed, dict):
        raise ModelError(f"{path}: 'files' must map file names to SHA-256, got {listed!r}")
    for file in with_sidecars(set_networks(manifest["ipm"])):
        if file not in listed:
            raise ModelError(f"{folder / file} is part of the set but not listed in {path}")
    for file, digest in sorted(listed.items()):
        target = folder / file
        if not target.is_file():
            raise ModelError(f"{target} is listed in {path} but missing")
        found = sha256_file(target)
        if found != digest:
            raise ModelError(
                f"{target} does not belong to this model set: {MANIFEST} lists sha256 "
                f"{digest}, the file has {found}"
            )
    expected = describe_set(folder, manifest["ipm"])
    for key in ("run_id", "data_hash"):
        if manifest[key] != expected[key]:
            raise ModelError(
                f"{path}: {key} {manifest[key]!r} but the sidecars record {expected[key]!r}"
            )
    return manifest


def _check_ipm_settings(path: Path, ipm) -> None:
    names = {f.name for f in fields(PhysicsConfig)}
    if isinstance(ipm, dict) and set(ipm) - set(SCENARIOS + OPTIONAL_SCENARIOS):
        unknown = sorted(set(ipm) - set(SCENARIOS + OPTIONAL_SCENARIOS))
        raise ModelError(f"{path}: unknown IPM scenarios {unknown}")
    for scenario in set_scenarios(ipm):
        entry = ipm.get(scenario) if isinstance(ipm, dict) else None
        if not isinstance(entry, dict) or not {"prefix", "friction_mu", "physics"} <= set(entry):
            raise ModelError(
                f"{path}: missing IPM settings (prefix, friction_mu, physics) "
                f"for scenario {scenario!r}"
            )
        mu = entry["friction_mu"]
        if isinstance(mu, bool) or not isinstance(mu, int | float) or not mu >= 0:
            raise ModelError(f"{path}: {scenario} friction_mu must be a number >= 0, got {mu!r}")
        physics = entry["physics"]
        if not isinstance(physics, dict) or not set(physics) <= names:
            found = sorted(physics) if isinstance(physics, dict) else physics
            raise ModelError(
                f"{path}: {scenario} physics must be PhysicsConfig settings "
                f"{sorted(names)}, found {found}"
            )
        if scenario == "artist":
            _check_presets(path, entry.get("presets_N"))


def _check_presets(path: Path, presets) -> None:
    ok = isinstance(presets, dict) and set(presets) == set(PRESET_LABELS)
    ok = ok and all(
        not isinstance(v, bool) and isinstance(v, int | float) and 0 < v < 1e4
        for v in presets.values()
    )
    if not ok:
        raise ModelError(
            f"{path}: artist presets_N must give a force level (N, > 0) for each of "
            f"{list(PRESET_LABELS)}, got {presets!r}"
        )


def _without_artist(config):
    """A training configuration without its artist stage (trained onto a set later)."""
    if isinstance(config, dict):
        return {k: v for k, v in config.items() if k != "artist"}
    return config


def _difference(a, b, where: str) -> str | None:
    """First place where two JSON values differ, as ``'where.key: a vs b'``, or None."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b), key=str):
            if key not in a or key not in b:
                return f"{where}.{key}: only in one of them"
            found = _difference(a[key], b[key], f"{where}.{key}")
            if found:
                return found
        return None
    return None if a == b else f"{where}: {a!r} vs {b!r}"


def describe_set(model_dir: str | os.PathLike, ipm: Mapping) -> dict:
    """Check that the sidecars of the set ``ipm`` in ``model_dir`` belong together.

    Returns ``{"run_id", "data_hash", "git_commit", "friction_mu": {scenario: float or
    None}, "physics": {scenario: dict}}`` as the sidecars record them. Raises
    ``ModelError`` naming the sidecar that disagrees with the others or with ``ipm``.
    """
    folder = Path(model_dir)
    sidecars = {name: read_sidecar(folder / name) for name in sorted(set_networks(ipm), key=_order)}
    for name, sidecar in sidecars.items():
        if sidecar.get("file", name) != name:
            raise ModelError(
                f"{folder / name}: its sidecar describes {sidecar['file']!r}, not {name!r}"
            )
        if sidecar["sha256"] != sha256_file(folder / name):
            raise ModelError(f"{folder / name}: the file does not match its sidecar's sha256")
    run_ids = {n: s["meta"].get("run_id") for n, s in sidecars.items() if s["meta"].get("run_id")}
    if not run_ids:
        raise ModelError(f"{folder}: no sidecar records a run_id; cannot tell its training run")
    run_id = _one_value(folder, run_ids, "training run (run_id)")
    data = {n: s["meta"].get("data_hash") for n, s in sidecars.items()}
    data_hash = _one_value(folder, data, "data (data_hash)")
    commits = Counter(s.get("git_commit", "unknown") for s in sidecars.values())
    ipm_names = [n for n in sidecars if not n.startswith(tuple(MODEL_FILES.values()))]
    restore_names = [n for n in sidecars if n not in ipm_names]
    reference = sidecars[ipm_names[0]]["meta"].get("training_config")
    for name in ipm_names[1:]:
        found = sidecars[name]["meta"].get("training_config")
        diff = _difference(_without_artist(reference), _without_artist(found), "config")
        if diff:
            raise ModelError(
                f"{folder / name} was trained with another configuration than "
                f"{ipm_names[0]} ({diff}): the files come from different training runs"
            )
    restoration = sidecars[restore_names[0]]["meta"].get("config")
    for name in restore_names:
        got = sidecars[name]["meta"].get("config")
        diff = _difference(got, restoration, "config")
        if diff is None and isinstance(reference, dict) and "restoration" in reference:
            diff = _difference(got, reference["restoration"], "config")
        if diff:
            raise ModelError(
                f"{folder / name} was trained with another restoration configuration than "
                f"the rest of the set ({diff})"
            )
    friction, physics, presets = {}, {}, {}
    for scenario in set_scenarios(ipm):
        parts = SCENARIO_PARTS[scenario]
        names = [f"{ipm_file(ipm[scenario]['prefix'], p)}.onnx" for p in parts]
        if scenario == "artist":
            presets[scenario] = sidecars[names[0]]["meta"].get("presets_N")
            given = ipm[scenario].get("presets_N")
            if given is not None and given != presets[scenario]:
                raise ModelError(
                    f"{MANIFEST} does not match {folder / names[0]}: artist presets_N "
                    f"{given!r} in the manifest, {presets[scenario]!r} in the sidecar"
                )
        mus = {n: sidecars[n]["meta"].get("friction_mu") for n in names}
        friction[scenario] = _one_value(folder, mus, f"{scenario} friction_mu", optional=True)
        recorded = {}
        for name in names:
            config = sidecars[name]["meta"].get("training_config")
            found = config.get(scenario, {}).get("physics") if isinstance(config, dict) else None
            if not isinstance(found, dict):
                raise ModelError(
                    f"{folder / name}: its sidecar does not record the {scenario} physics "
                    f"settings (meta.training_config.{scenario}.physics)"
                )
            recorded[name] = found
        physics[scenario] = recorded[names[0]]
        entry = ipm[scenario]
        for name, found in recorded.items():
            diff = _difference(entry.get("physics") or found, found, f"{scenario}.physics")
            if diff:
                raise ModelError(
                    f"{MANIFEST} does not match {folder / name}: {diff} (manifest vs sidecar)"
                )
            mu = friction[scenario]
            given = entry.get("friction_mu")
            if mu is not None and given is not None and given != mu:
                raise ModelError(
                    f"{MANIFEST} does not match {folder / name}: {scenario} friction_mu "
                    f"{entry['friction_mu']!r} in the manifest, {mu!r} in the sidecar"
                )
    return {
        "run_id": run_id,
        "data_hash": data_hash,
        "git_commit": commits.most_common(1)[0][0],
        "friction_mu": friction,
        "physics": physics,
        "presets_N": presets,
    }


def _order(name: str) -> tuple[bool, str]:
    """IPM networks first (the reference for the training configuration), then by name."""
    return (name in MODEL_FILES.values(), name)


def _one_value(folder: Path, values: dict, what: str, optional: bool = False):
    present = {n: v for n, v in values.items() if v is not None}
    if not present:
        if optional:
            return None
        raise ModelError(f"{folder}: no sidecar records its {what}")
    if optional and len(present) < len(values):
        name = next(n for n in values if values[n] is None)
        raise ModelError(f"{folder / name}: its sidecar does not record the {what}")
    counts = Counter(present.values())
    majority = counts.most_common(1)[0][0]
    for name, value in present.items():
        if value != majority:
            raise ModelError(
                f"{folder / name} comes from another {what} than the rest of the set: "
                f"{value!r}, the others {majority!r}"
            )
    if not optional and len(present) < len(values):
        name = next(n for n in values if values[n] is None)
        raise ModelError(f"{folder / name}: its sidecar does not record its {what}")
    return majority


def build_manifest(model_dir: str | os.PathLike, ipm: Mapping) -> dict:
    """The ``ldp.json`` content for the set in ``model_dir`` (see the module docstring).

    ipm: ``{scenario: {"prefix": str, "friction_mu": float or None, "physics": dict or
    None}}``; a None (or absent) friction μ or physics is taken from the IPM sidecars, a
    given one must equal what they record. Raises ``ModelError`` when the files do not
    belong together.
    """
    folder = Path(model_dir)
    info = describe_set(folder, ipm)
    settings = {}
    for scenario in set_scenarios(ipm):
        entry = ipm[scenario]
        mu = entry.get("friction_mu")
        mu = info["friction_mu"][scenario] if mu is None else mu
        if mu is None:
            raise ModelError(
                f"{folder}: the {scenario} friction_mu is recorded in no sidecar; give it "
                f"(`ldp models manifest` takes it from an existing {MANIFEST})"
            )
        settings[scenario] = {
            "prefix": entry["prefix"],
            "friction_mu": float(mu),
            "physics": dict(entry.get("physics") or info["physics"][scenario]),
        }
        if scenario == "artist":
            settings[scenario]["presets_N"] = info["presets_N"][scenario]
    _check_ipm_settings(folder / MANIFEST, settings)
    files = {
        file: sha256_file(folder / file) for file in with_sidecars(sorted(set_networks(settings)))
    }
    manifest = {
        "format_version": MANIFEST_VERSION,
        "run_id": info["run_id"],
        "git_commit": info["git_commit"],
        "data_hash": info["data_hash"],
        "initial_velocity": "zero",
        "ipm": settings,
        "files": files,
    }
    manifest["manifest_sha256"] = manifest_digest(manifest)
    return manifest


def write_manifest(model_dir: str | os.PathLike, ipm: Mapping) -> Path:
    """Build (``build_manifest``) and write ``<model_dir>/ldp.json`` atomically; returns it."""
    manifest = build_manifest(model_dir, ipm)
    path = Path(model_dir) / MANIFEST
    return write_atomic(path, json.dumps(manifest, indent=2) + "\n", what="the manifest")
