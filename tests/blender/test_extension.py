"""The extension package: zip contents, reversible registration, the panel's draw, the
command line it registers (``blender -b --command ldp_bake``)."""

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


def _register_recording(fresh, monkeypatch):
    """Re-enable the extension with ``bpy.utils.(un)register_cli_command`` recorded (and
    still done): returns the list of calls ``(what, args)``."""
    import addon_utils

    calls = []
    real_register, real_unregister = (
        bpy.utils.register_cli_command,
        bpy.utils.unregister_cli_command,
    )

    def register(command_id, execute):
        handle = real_register(command_id, execute)
        calls.append(("register", (command_id, execute, handle)))
        return handle

    def unregister(handle):
        calls.append(("unregister", (handle,)))
        return real_unregister(handle)

    monkeypatch.setattr(bpy.utils, "register_cli_command", register)
    monkeypatch.setattr(bpy.utils, "unregister_cli_command", unregister)
    addon_utils.disable(fresh.__name__, default_set=True)
    assert addon_utils.enable(fresh.__name__, default_set=True) is not None
    return calls


def test_the_extension_registers_its_command_line(fresh, monkeypatch):
    """``blender --command ldp_bake`` exists because register() registers it, and
    unregister() removes exactly that handle."""
    import addon_utils

    calls = _register_recording(fresh, monkeypatch)
    (registered,) = [args for what, args in calls if what == "register"]
    command_id, execute, handle = registered
    assert command_id == "ldp_bake" and command_id.isidentifier()
    assert execute.__module__ == f"{fresh.__name__}.command" and callable(execute)
    addon_utils.disable(fresh.__name__, default_set=True)
    try:
        assert ("unregister", (handle,)) in calls
    finally:
        assert addon_utils.enable(fresh.__name__, default_set=True) is not None


def test_the_registered_command_bakes_a_scene(fresh, monkeypatch, tmp_path, capsys):
    """The function Blender calls for ``blender -b --command ldp_bake ARGS``, called with
    ARGS as a list (the bpy module has no ``--command``), end to end on a small scene."""
    from .helpers import _fcurves

    calls = _register_recording(fresh, monkeypatch)
    (execute,) = [args[1] for what, args in calls if what == "register"]
    scene = {
        "version": 1, "fps": 30, "frames": 24, "seed": 1,
        "people": [{"name": "runner", "mass_kg": 72, "pose": "default"}],
        "pushes": [{"person": "runner", "start_frame": 4, "duration_frames": 6,
                    "preset": "strong", "direction_deg": 90}],
    }  # fmt: skip
    (tmp_path / "s.json").write_text(json.dumps(scene))
    out = tmp_path / "baked" / "s.blend"
    argv = ["--scene", str(tmp_path / "s.json"), "--out", str(out), "--frame-start", "5"]
    assert execute(argv) == 0
    printed = capsys.readouterr().out
    assert "[ldp_bake] predicting 100%" in printed and f"[ldp_bake] wrote {out}" in printed
    assert sorted(p.name for p in out.parent.iterdir()) == ["s.blend"]  # no temporary left

    bpy.ops.wm.open_mainfile(filepath=str(out), use_scripts=False)
    runner = bpy.data.objects["runner"]
    assert runner.ldp.baked and bpy.context.scene.frame_start == 5
    action = bpy.data.actions["runner.LDP"]
    keyed = {int(round(k.co[0])) for curve in _fcurves(action) for k in curve.keyframe_points}
    assert keyed == set(range(9, 29)), "keys from the push (5 + 4) to the last frame (5 + 23)"
    strips = [s.action for t in runner.animation_data.nla_tracks for s in t.strips]
    assert action in strips


def test_the_command_reports_bad_arguments_without_exiting(fresh, capsys, tmp_path):
    """Bad arguments and --help give a status, not a SystemExit (for callers other than
    Blender); a bad file is one line naming it."""
    execute = fresh.command.execute
    assert execute(["--help"]) == 0
    assert "--scene" in capsys.readouterr().out
    assert execute(["--scene", "s.json"]) == 2
    assert "the following arguments are required: --out" in capsys.readouterr().err
    out = tmp_path / "o.blend"
    assert execute(["--scene", str(tmp_path / "nope.json"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"ldp_bake: error: scene file not found: {tmp_path / 'nope.json'}"]
    assert not out.exists()
