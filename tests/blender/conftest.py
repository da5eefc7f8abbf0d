"""Fixtures of the add-on tier: headless Blender (the ``bpy`` module, extra ``blender``).

Blender's user folders point at a temporary directory for the whole session (set in this
package's ``__init__`` before ``bpy`` is imported), so nothing is written into the home
folder. The extension zip is built once per session by ``scripts/build_extension.py``
(onnxruntime wheels cached under ``build/wheel_cache``) and installed into that clean
Blender with ``extensions.package_install_files``. Each test then starts from an empty file.
"""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

import pytest

from . import USER_DIR

EXT_ID = "ldp_push"
HAVE_BPY = importlib.util.find_spec("bpy") is not None
#: Without bpy only the pure-geometry tests run.
collect_ignore_glob = [] if HAVE_BPY else ["test_[!p]*.py"]


def pytest_sessionfinish(session, exitstatus):  # noqa: ARG001
    shutil.rmtree(USER_DIR, ignore_errors=True)


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory) -> Path:
    """The extension zip, built once per session."""
    from .helpers import load_script

    out = tmp_path_factory.mktemp("dist")
    assert load_script("build_extension").main(["--out", str(out)]) == 0
    (zip_path,) = out.glob(f"{EXT_ID}-*.zip")
    return zip_path


@pytest.fixture(scope="session")
def addon(extension_zip):
    """The installed and enabled extension's module (``bl_ext.user_default.ldp_push``)."""
    import addon_utils
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = bpy.ops.extensions.package_install_files(
        filepath=str(extension_zip), repo="user_default", enable_on_install=True
    )
    assert result == {"FINISHED"}
    name = f"bl_ext.user_default.{EXT_ID}"
    module = addon_utils.enable(name, default_set=True)
    assert module is not None and name in bpy.context.preferences.addons
    return module


@pytest.fixture
def fresh(addon):
    """An empty file with the add-on enabled and default preferences; yields the module."""
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    prefs = bpy.context.preferences.addons[addon.__name__].preferences
    prefs.model_dir = ""
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 60, 1.0
    scene.frame_start, scene.frame_end, scene.frame_current = 1, 120, 1
    scene.cursor.location = (0.0, 0.0, 0.0)
    yield addon


@pytest.fixture(scope="session")
def predictor():
    """The oracle: ``ldp_core.predict.ScenePredictor`` on the repository's models."""
    from ldp_core.predict import ScenePredictor

    return ScenePredictor()
