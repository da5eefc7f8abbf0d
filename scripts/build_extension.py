"""Build the Blender extension zip: ``python scripts/build_extension.py --out DIR``.

Writes ``DIR/<id>-<version>.zip`` (id and version from ``blender_addon/blender_manifest.toml``)
through Blender's own extension CLI (``blender_ext.py build``, then ``validate``). The zip
holds the add-on, the shipped model set (``models/ldp.json`` and the files it lists, not
``fraction_25`` or training logs) and wheels: ``ldp_core`` built from this repository with
``pip wheel --no-deps``, and onnxruntime for CPython 3.11 (Blender 4.2–5.0) and 3.13
(Blender 5.1+) on Linux x86_64, Windows x64 and macOS arm64. No numpy (Blender ships it),
no torch. onnxruntime wheels are downloaded once into ``build/wheel_cache`` and reused.

The CLI is found in the ``bpy`` module's install (``--blender-ext PATH`` overrides). Exit
status 2 with one line on stderr for a problem the user can fix (no network, no bpy, ...).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import importlib.util
import json
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ADDON = ROOT / "blender_addon"
MODELS = ROOT / "models"
CACHE = ROOT / "build" / "wheel_cache"
PYTHONS = ("3.11", "3.13")
#: Blender platform → pip platform tag asked for, and the tag the wheel name must contain.
PLATFORMS = {
    "linux-x64": ("manylinux_2_28_x86_64", "x86_64"),
    "windows-x64": ("win_amd64", "win_amd64"),
    "macos-arm64": ("macosx_14_0_arm64", "arm64"),
}
MANIFEST_MARK = "# scripts/build_extension.py adds"


class BuildError(Exception):
    """A problem the user can fix; printed as one line."""


def _run(cmd: list[str], what: str) -> str:
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
        raise BuildError(f"{what} failed ({' | '.join(tail)})")
    return done.stdout


def find_blender_ext(given: str | None) -> Path:
    """Path of Blender's ``blender_ext.py`` (from the bpy module unless given)."""
    if given:
        path = Path(given)
    else:
        spec = importlib.util.find_spec("bpy")
        if spec is None or not spec.submodule_search_locations:
            raise BuildError("bpy is not installed: pip install bpy, or pass --blender-ext PATH")
        base = Path(next(iter(spec.submodule_search_locations)))
        found = sorted(base.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
        if not found:
            raise BuildError(f"no blender_ext.py under {base}; pass --blender-ext PATH")
        path = found[-1]
    if not path.is_file():
        raise BuildError(f"blender_ext.py not found: {path}")
    return path


def onnxruntime_wheels(version: str) -> list[Path]:
    """The onnxruntime wheels for every Python and platform, from the cache or PyPI."""
    CACHE.mkdir(parents=True, exist_ok=True)
    wheels = []
    for py in PYTHONS:
        tag = "cp" + py.replace(".", "")
        for pip_platform, marker in PLATFORMS.values():
            pattern = f"onnxruntime-{version}-{tag}-{tag}-*{marker}*.whl"
            found = sorted(CACHE.glob(pattern))
            if not found:
                print(f"[build] downloading onnxruntime {version} for {tag} {pip_platform}")
                _run(
                    [sys.executable, "-m", "pip", "download", "-q", "--only-binary=:all:",
                     "--no-deps", "--platform", pip_platform, "--python-version", py,
                     "--implementation", "cp", "-d", str(CACHE), f"onnxruntime=={version}"],
                    f"downloading onnxruntime {version} for {tag} {pip_platform}",
                )  # fmt: skip
                found = sorted(CACHE.glob(pattern))
            if not found:
                raise BuildError(f"no onnxruntime {version} wheel for {tag} {pip_platform}")
            wheels.append(found[-1])
    return wheels


def ldp_core_wheel(out_dir: Path) -> Path:
    """Build the ``ldp_core`` wheel (project ``ldp-push``) from this repository."""
    command = [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
               "--ignore-requires-python", "-w", str(out_dir), str(ROOT)]  # fmt: skip
    try:  # the installed setuptools first (fast, offline); else pip's isolated build
        _run([*command, "--no-build-isolation"], "building the ldp_core wheel")
    except BuildError:
        _run(command, "building the ldp_core wheel")
    found = sorted(out_dir.glob("ldp_push-*.whl"))
    if len(found) != 1:
        raise BuildError(f"expected one ldp_push wheel in {out_dir}, found {len(found)}")
    return found[0]


def model_files() -> list[Path]:
    """``models/ldp.json`` and the files its ``files`` table lists."""
    manifest_path = MODELS / "ldp.json"
    try:
        listed = json.loads(manifest_path.read_text())["files"]
    except (OSError, json.JSONDecodeError, KeyError) as exc:
        raise BuildError(f"cannot read the model list in {manifest_path}: {exc}") from None
    files = [manifest_path] + [MODELS / name for name in sorted(listed)]
    missing = [f.name for f in files if not f.is_file()]
    if missing:
        raise BuildError(f"models/ is missing {', '.join(missing)}")
    return files


def stage(stage_dir: Path, wheels: list[Path]) -> None:
    """Lay out the extension's source folder: add-on, models, wheels, full manifest."""
    shutil.copytree(ADDON, stage_dir, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    (stage_dir / "models").mkdir()
    for path in model_files():
        shutil.copy2(path, stage_dir / "models" / path.name)
    (stage_dir / "wheels").mkdir()
    for wheel in wheels:
        shutil.copy2(wheel, stage_dir / "wheels" / wheel.name)
    manifest = stage_dir / "blender_manifest.toml"
    text = manifest.read_text()
    if MANIFEST_MARK not in text:
        raise BuildError(f"{manifest}: the line starting '{MANIFEST_MARK}' is missing")
    listing = ", ".join(f'"./wheels/{w.name}"' for w in wheels)
    platforms = ", ".join(f'"{p}"' for p in PLATFORMS)
    head, tail = text.split(MANIFEST_MARK, 1)
    text = f"{head}platforms = [{platforms}]\nwheels = [{listing}]\n\n{MANIFEST_MARK}{tail}"
    manifest.write_text(text)
    tomllib.loads(text)


def build(out_dir: Path, blender_ext: Path, onnxruntime_version: str) -> Path:
    """Build and validate the zip; returns its path."""
    manifest = tomllib.loads((ADDON / "blender_manifest.toml").read_text())
    target = out_dir / f"{manifest['id']}-{manifest['version']}.zip"
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ldp_ext_") as tmp:
        tmp = Path(tmp)
        wheels = [ldp_core_wheel(tmp / "ldp_wheel"), *onnxruntime_wheels(onnxruntime_version)]
        stage(tmp / "src", wheels)
        (tmp / "out").mkdir()
        print(f"[build] building {target.name} with {blender_ext}")
        _run(
            [sys.executable, str(blender_ext), "build", "--source-dir", str(tmp / "src"),
             "--output-dir", str(tmp / "out")],
            "blender_ext build",
        )  # fmt: skip
        built = tmp / "out" / target.name
        if not built.is_file():
            raise BuildError(f"blender_ext build did not write {built.name}")
        _run([sys.executable, str(blender_ext), "validate", str(built)], "blender_ext validate")
        shutil.move(built, target)
    return target


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Build the LDP Push Blender extension zip.")
    parser.add_argument("--out", required=True, help="Folder the zip is written to.")
    parser.add_argument("--blender-ext", help="Path of Blender's blender_ext.py (CLI).")
    parser.add_argument(
        "--onnxruntime-version",
        help="onnxruntime version to bundle (default: the one installed here).",
    )
    args = parser.parse_args(argv)
    try:
        version = args.onnxruntime_version or importlib.metadata.version("onnxruntime")
        zip_path = build(Path(args.out), find_blender_ext(args.blender_ext), version)
    except (BuildError, importlib.metadata.PackageNotFoundError) as exc:
        print(f"build_extension: error: {exc}", file=sys.stderr)
        return 2
    print(f"[build] wrote {zip_path} ({zip_path.stat().st_size / 2**20:.1f} MiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
