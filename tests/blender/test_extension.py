"""The extension package: zip contents, reversible registration, the panel's draw."""

from __future__ import annotations

import json
import tomllib
import zipfile
from pathlib import Path
from types import SimpleNamespace

import bpy
import pytest

from .helpers import REPO


def test_zip_holds_addon_models_and_wheels(extension_zip):
    with zipfile.ZipFile(extension_zip) as zf:
        names = set(zf.namelist())
        manifest = tomllib.loads(zf.read("blender_manifest.toml").decode())
    assert manifest["id"] == "ldp_push" and manifest["schema_version"] == "1.0.0"
    assert manifest["blender_version_min"] == "4.2.0"
    assert set(manifest["platforms"]) == {"linux-x64", "windows-x64", "macos-arm64"}
    wheels = [w.removeprefix("./") for w in manifest["wheels"]]
    assert set(wheels) <= names
    ort = [w for w in wheels if "onnxruntime-" in w]
    for tag in ("cp311", "cp313"):
        for platform in ("manylinux", "win_amd64", "macosx"):
            assert sum(tag in w and platform in w for w in ort) == 1, (tag, platform)
    assert any(w.startswith("wheels/ldp_push-") for w in wheels)
    assert not any(k in w for w in names for k in ("numpy-", "torch-"))
    listed = json.loads((REPO / "models" / "ldp.json").read_text())["files"]
    models = {n.removeprefix("models/") for n in names if n.startswith("models/")}
    assert models == set(listed) | {"ldp.json"}
    assert "__init__.py" in names and "adapter.py" in names


def test_registration_is_reversible(fresh):
    import addon_utils

    name = fresh.__name__
    assert hasattr(bpy.types.Scene, "ldp") and hasattr(bpy.types, "LDP_PT_main")
    idnames = [cls.bl_idname for cls in fresh.operators.classes]
    assert idnames and all(i.startswith("ldp.") for i in idnames)
    addon_utils.disable(name, default_set=True)
    try:
        assert not hasattr(bpy.types.Scene, "ldp") and not hasattr(bpy.types.Object, "ldp")
        assert not hasattr(bpy.types, "LDP_PT_main") and not hasattr(bpy.types, "LDP_OT_bake")
    finally:
        assert addon_utils.enable(name, default_set=True) is not None
    assert hasattr(bpy.types.Object, "ldp") and hasattr(bpy.types, "LDP_OT_bake")


class RecordingLayout:
    """Stands in for ``UILayout``: records every property, operator and list it is given."""

    def __init__(self, log):
        self.log = log
        self.enabled = True

    def _sub(self, *_args, **_kwargs):
        return RecordingLayout(self.log)

    row = column = box = split = _sub

    def label(self, text="", **_kwargs):
        self.log.append(("label", text))

    def prop(self, data, name, **_kwargs):
        self.log.append(("prop", data, name))

    def prop_search(self, data, name, search_data, search_prop, **_kwargs):
        self.log.append(("prop", data, name))
        self.log.append(("prop", search_data, search_prop))

    def operator(self, idname, **_kwargs):
        self.log.append(("operator", idname))
        return SimpleNamespace()

    def template_list(self, list_type, _list_id, data, prop, active_data, active_prop, **_kw):
        self.log.append(("list", list_type))
        self.log.append(("prop", data, prop))
        self.log.append(("prop", active_data, active_prop))


def _draw_panel(addon):
    log = []
    addon.panel.LDP_PT_main.draw(SimpleNamespace(layout=RecordingLayout(log)), bpy.context)
    for push in bpy.context.scene.ldp.pushes:
        addon.panel.LDP_UL_pushes.draw_item(
            None, bpy.context, RecordingLayout(log), None, push, 0, None, ""
        )
    active = bpy.context.active_object
    if active is not None and active.type == "ARMATURE":
        for entry in active.ldp.bone_map:
            addon.panel.LDP_UL_bone_map.draw_item(
                None, bpy.context, RecordingLayout(log), active.ldp, entry, 0, None, ""
            )
    return log


def _check(log) -> None:
    for entry in log:
        if entry[0] == "prop":
            _, data, name = entry
            assert name in data.bl_rna.properties, f"{type(data).__name__} has no {name}"
        elif entry[0] == "operator":
            module, op = entry[1].split(".")
            getattr(getattr(bpy.ops, module), op).get_rna_type()  # KeyError when missing
        elif entry[0] == "list":
            assert hasattr(bpy.types, entry[1]), entry[1]


def test_panel_uses_only_existing_properties_and_operators(fresh):
    bpy.ops.ldp.add_character(name="A")
    assert bpy.ops.ldp.detect_bone_map() == {"FINISHED"}
    assert len(bpy.context.active_object.ldp.bone_map) == 22
    for kind in ("PRESET", "VECTOR"):
        bpy.ops.ldp.add_push(kind=kind, start_frame=5)
    scene = bpy.context.scene
    generalized = scene.ldp.pushes.add()
    generalized.kind = "GENERALIZED"
    for index in range(len(scene.ldp.pushes)):
        scene.ldp.active_push_index = index
        log = _draw_panel(fresh)
        _check(log)
    used = {e[2] for e in log if e[0] == "prop"}
    assert {"mass_kg", "pushes", "frame_start", "friction", "height_m", "bone_map", "bone",
            "bones", "blend_in_frames"} <= used  # fmt: skip
    assert {e[1] for e in log if e[0] == "operator"} == {
        "ldp.add_character", "ldp.import_bvh", "ldp.add_push", "ldp.remove_push",
        "ldp.bake", "ldp.clear_bake", "ldp.retime_pushes", "ldp.detect_bone_map",
        "ldp.clear_bone_map", "ldp.import_bone_map", "ldp.export_bone_map",
    }  # fmt: skip
    assert not [e for e in log if e[0] == "label" and "unavailable" in e[1]]


def test_panel_says_in_one_line_when_models_are_missing(fresh, tmp_path):
    prefs = bpy.context.preferences.addons[fresh.__name__].preferences
    prefs.model_dir = str(tmp_path)
    log = _draw_panel(fresh)
    _check(log)
    lines = [e[1] for e in log if e[0] == "label" and "unavailable" in e[1]]
    assert lines == [f"LDP unavailable: no models in {Path(tmp_path)} (ldp.json missing)"]


def test_panel_names_a_missing_python_module(fresh, monkeypatch):
    real = fresh.runtime.importlib.util.find_spec
    monkeypatch.setattr(
        fresh.runtime.importlib.util,
        "find_spec",
        lambda name, *a: None if name == "onnxruntime" else real(name, *a),
    )
    assert fresh.runtime.problem(bpy.context) == (
        "LDP unavailable: Python module 'onnxruntime' cannot be imported"
    )


@pytest.mark.parametrize("op", ["bake", "clear_bake", "add_push", "add_character"])
def test_operators_register_undo(fresh, op):
    cls = getattr(bpy.types, f"LDP_OT_{op}")
    assert {"REGISTER", "UNDO"} <= set(cls.bl_options)
