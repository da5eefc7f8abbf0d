"""The LDP runtime as seen from Blender: the model folder, the cached predictor, and one line
saying why the runtime cannot be used (onnxruntime or the models missing).

The bundled ``models/`` folder (put there by ``scripts/build_extension.py``) is used unless
the add-on preferences name another folder; a development copy without it falls back to the
repository's models (``ScenePredictor(None)``).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import bpy

try:
    from ldp_core.errors import LDPError, ModelError
except ImportError:  # the panel explains; operators cannot run without ldp_core anyway

    class LDPError(Exception):
        """Stand-in so that the add-on registers without ldp_core."""

    class ModelError(LDPError):
        """Stand-in so that the add-on registers without ldp_core."""


ADDON_DIR = Path(__file__).resolve().parent
BUNDLED_MODELS = ADDON_DIR / "models"
_PREDICTORS: dict[tuple, object] = {}


class LDP_AP_preferences(bpy.types.AddonPreferences):
    """Add-on preferences: an optional model folder."""

    bl_idname = __package__

    model_dir: bpy.props.StringProperty(
        name="Model Folder",
        subtype="DIR_PATH",
        default="",
        description="Folder with ldp.json and the ONNX models; empty uses the bundled models.",
    )

    def draw(self, _context):
        self.layout.prop(self, "model_dir")


def model_dir(context) -> Path | None:
    """The model folder to use: preferences, else the bundled folder, else None (repository)."""
    addon = context.preferences.addons.get(__package__)
    chosen = addon.preferences.model_dir if addon and addon.preferences else ""
    if chosen:
        return Path(bpy.path.abspath(chosen))
    return BUNDLED_MODELS if BUNDLED_MODELS.is_dir() else None


def problem(context) -> str | None:
    """One line saying why baking cannot work here, or None when the runtime looks usable."""
    for module in ("numpy", "onnxruntime", "ldp_core"):
        if importlib.util.find_spec(module) is None:
            return f"LDP unavailable: Python module '{module}' cannot be imported"
    folder = model_dir(context)
    if folder is not None and not (folder / "ldp.json").is_file():
        return f"LDP unavailable: no models in {folder} (ldp.json missing)"
    return None


def _fingerprint(folder: Path | None) -> tuple:
    if folder is None or not folder.is_dir():
        return (str(folder),)
    stats = sorted((p.name, p.stat().st_size, p.stat().st_mtime_ns) for p in folder.iterdir())
    return (str(folder), *stats)


def predictor(context):
    """The ``ldp_core.predict.ScenePredictor`` for the current model folder, loaded once.

    Raises ``ModelError`` when onnxruntime or the models cannot be loaded.
    """
    folder = model_dir(context)
    key = _fingerprint(folder)
    if key not in _PREDICTORS:
        try:
            from ldp_core.predict import ScenePredictor
        except ImportError as exc:
            raise ModelError(f"the LDP runtime cannot be imported: {exc}") from None
        _PREDICTORS.clear()
        _PREDICTORS[key] = ScenePredictor(folder)
    return _PREDICTORS[key]


def register() -> None:
    bpy.utils.register_class(LDP_AP_preferences)


def unregister() -> None:
    _PREDICTORS.clear()
    bpy.utils.unregister_class(LDP_AP_preferences)
