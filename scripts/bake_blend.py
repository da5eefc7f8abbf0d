"""Bake a scene file into a .blend from a checkout: a thin wrapper of the extension's command.

    python scripts/bake_blend.py --scene S.json --out OUT.blend ...   # with the bpy module
    blender -b --python-exit-code 1 -P scripts/bake_blend.py -- --scene S.json --out OUT.blend

The bake itself is the extension's ``blender_addon/command.py``, the same code as
``blender -b --command ldp_bake --scene S.json --out OUT.blend [--blend IN.blend]
[--frame-start F] [--blend-in N]`` (the form for farms and pipelines: it needs only Blender
with the extension installed). This script takes the same arguments; it is for a checkout
and for the ``bpy`` module, which has no ``--command``. The add-on is the installed
extension ``ldp_push`` when Blender has it, else the copy in this repository's
``blender_addon/`` (which needs ``ldp_core`` importable, as in ``.venv``). Errors are one line
``bake_blend: error: …`` on stderr, exit status 2.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import bpy

ROOT = Path(__file__).resolve().parents[1]
ADDON_NAME = "ldp_push"


def load_addon():
    """The add-on's module: the enabled extension if Blender has one, else the repo copy."""
    import addon_utils

    for repo in bpy.context.preferences.extensions.repos:
        name = f"bl_ext.{repo.module}.{ADDON_NAME}"
        if name in bpy.context.preferences.addons:
            return sys.modules[name]
        if repo.enabled and (Path(repo.directory) / ADDON_NAME).is_dir():
            module = addon_utils.enable(name, default_set=False)
            if module is not None:
                return module
    if ADDON_NAME in sys.modules:
        return sys.modules[ADDON_NAME]
    spec = importlib.util.spec_from_file_location(
        ADDON_NAME,
        ROOT / "blender_addon" / "__init__.py",
        submodule_search_locations=[str(ROOT / "blender_addon")],
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[ADDON_NAME] = module
    spec.loader.exec_module(module)
    module.register()
    return module


def main(argv: list[str] | None = None) -> int:
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
    if importlib.util.find_spec("ldp_core") is None and not _have_extension():
        print(
            "bake_blend: error: ldp_core cannot be imported: install the LDP Push extension "
            "in this Blender, or run with the project's Python (.venv)",
            file=sys.stderr,
        )
        return 2
    return load_addon().command.main(argv, prog="bake_blend")


def _have_extension() -> bool:
    return any(
        (Path(repo.directory) / ADDON_NAME).is_dir()
        for repo in bpy.context.preferences.extensions.repos
        if repo.enabled
    )


if __name__ == "__main__":
    sys.exit(main())
