"""The extension's command line: bake a scene file into a .blend, headless.

    blender -b --command ldp_bake --scene S.json --out OUT.blend [--blend IN.blend]
        [--frame-start F] [--blend-in N] [--blend-back N]

Registered by the extension (``bpy.utils.register_cli_command``), so any Blender 4.2+ with
the extension installed and enabled bakes without an ldp-push checkout: this is the
command of the farm (``ldp farm``, the Flamenco job type) and of pipelines. ``--command``
takes every argument after its id, so Blender's own options (``-b``) go before it; not
``--factory-startup``, which leaves the extension disabled. ``blender -b --command ldp_bake
--help`` prints the arguments. ``scripts/bake_blend.py`` is a thin wrapper that runs this
same code from a checkout or with the ``bpy`` module.

The scene file is the one ``ldp predict`` takes (``docs/SCENES.md``); a person may also
name an armature of ``--blend`` instead of a pose: ``{"name": "A", "mass_kg": 80,
"armature": "Rig", "bone_map": "mixamo"}`` — any humanoid rig: its bone map is
``bone_map`` when given (a preset name or a JSON file, relative to the scene file; stored on
the armature, in place of its own), else the one stored on it, else detected from its bone
names; ``mass_kg`` may be left out (then from its height). Its
animated pose at the first push's frame is where the reaction starts (no position or
heading then). Every other person becomes a new character (armature named after the
person, bones ``joint_0 … joint_21``, mannequin mesh). Scene frame k is Blender frame
``F + k`` (F = 1 by default); the scene's frame rate and range, pushes, friction and seed
replace those of the .blend, and only the scene's people take part. The .blend is opened
with its auto-run scripts off (``use_scripts=False``, whatever ``-y`` or the preferences
say), so a file from elsewhere runs no code. The result is written to ``--out`` atomically
(never over ``--blend``). Progress lines go to stdout; a failure prints one line
``ldp_bake: error: …`` on stderr, writes nothing and returns status 2; Blender exits with
the command's return value, and with 1 after an unexpected exception (its traceback printed).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import bpy

from . import adapter, bake, bone_maps, retarget, rig, runtime

#: The id of ``blender --command <id>``.
COMMAND_ID = "ldp_bake"
_PERSON_ARMATURE_KEYS = {"name", "mass_kg", "armature", "bone_map"}
_handle = None


class BakeBlendError(Exception):
    """A problem with the command line or files; printed as one line."""


class _Parser(argparse.ArgumentParser):
    """Raises ``_ParserExit`` instead of ``SystemExit``, so that ``execute`` returns its status
    to whoever calls it (Blender would turn a ``SystemExit`` into the exit status itself, a
    pipeline calling ``execute`` directly would not)."""

    def exit(self, status=0, message=None):
        if message:
            print(message, file=sys.stderr, end="")
        raise _ParserExit(status)


class _ParserExit(Exception):
    def __init__(self, status: int):
        super().__init__(status)
        self.status = status


def arguments(argv: list[str], prog: str = COMMAND_ID) -> argparse.Namespace:
    """Parse the bake's arguments; raises ``_ParserExit`` for ``--help`` and bad arguments."""
    parser = _Parser(prog=prog, description=__doc__.split("\n")[0])
    parser.add_argument("--scene", required=True, help="Scene file (JSON, version 1).")
    parser.add_argument("--out", required=True, help="The .blend file to write.")
    parser.add_argument("--blend", help="A .blend to start from (not modified).")
    parser.add_argument(
        "--frame-start", type=int, default=1, help="Blender frame of scene frame 0 (default 1)."
    )
    parser.add_argument(
        "--blend-in", type=int, default=None,
        help="Frames over which reactions blend in from the rigs' own animation "
        "(default: the .blend's LDP setting, 4 in a new file).",
    )  # fmt: skip
    parser.add_argument(
        "--blend-back", type=int, default=None,
        help="Frames over which a character at rest blends back into its own animation, "
        "moved to where the reaction left it (default: the .blend's LDP setting, 0 = off, "
        "in a new file).",
    )  # fmt: skip
    return parser.parse_args(argv)


def _read_json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BakeBlendError(f"scene file not found: {path}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BakeBlendError(f"scene file {path} is not valid JSON: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("people"), list):
        raise BakeBlendError(f"scene file {path}: expected an object with a 'people' list")
    return data


def _apply_bone_map(obj, spec, field: str, base_dir: Path) -> None:
    """Store the bone map ``spec`` (a preset name or a JSON file) on ``obj``."""
    from ldp_core.errors import SceneError

    if not isinstance(spec, str) or not spec:
        raise SceneError(f"scene: {field}: expected a preset name or a JSON file path")
    table = bone_maps.presets()
    if spec in table:
        chosen = table[spec]
    elif spec.endswith(".json"):
        path = Path(spec) if Path(spec).is_absolute() else base_dir / spec
        chosen = bone_maps.load(path)
    else:
        raise SceneError(f"scene: {field}: unknown preset {spec!r}; presets: "
                         f"{', '.join(table)}, or a .json file")  # fmt: skip
    bones, missing = bone_maps.resolve(chosen, [b.name for b in obj.data.bones])
    needed = bone_maps.required(missing)  # head, hands, toes, all but one spine may be absent
    if needed:
        raise SceneError(f"scene: {field}: armature {obj.name!r} lacks, in map "
                         f"{chosen.name!r}, {bone_maps.lacking(needed)}; name their bones in "
                         "a bone map JSON file, or map them in the LDP panel (Bone "
                         "Map)")  # fmt: skip
    adapter.store_map(obj, chosen.name, bones)


def _resolve_armatures(data: dict, frame_start: int, base_dir: Path) -> dict:
    """Replace ``"armature"`` people by a stand-in pose (a Motion, read at ``frame_start``;
    the bake reads the pose again at its first frame) for validating the scene; returns
    person name → armature object."""
    from ldp_core.errors import SceneError

    scene = bpy.context.scene
    fps = data.get("fps", 60)
    rigs = {}
    for i, person in enumerate(data["people"]):
        if not isinstance(person, dict) or "armature" not in person:
            continue
        extra = sorted(set(person) - _PERSON_ARMATURE_KEYS)
        if extra:
            raise SceneError(f"scene: people[{i}]: with 'armature' only name, mass_kg and "
                             f"bone_map are allowed, found {extra[0]!r}")  # fmt: skip
        obj = bpy.data.objects.get(str(person["armature"]))
        if obj is None or obj.type != "ARMATURE":
            what = "no object" if obj is None else "not an armature:"
            raise SceneError(f"scene: people[{i}].armature: {what} {person['armature']!r} "
                             f"in the .blend")  # fmt: skip
        if "bone_map" in person:
            _apply_bone_map(obj, person["bone_map"], f"people[{i}].bone_map", base_dir)
        rigs[person.get("name")] = obj
    if rigs:
        current = scene.frame_current
        try:
            with adapter.pre_bake_state(list(rigs.values())):
                scene.frame_set(frame_start)
                poses = {n: adapter.read_pose(o, 1.0 / fps) for n, o in rigs.items()}
        finally:
            scene.frame_set(current)
        for person in data["people"]:
            if isinstance(person, dict) and "armature" in person:
                person.pop("armature")
                person.pop("bone_map", None)
                pose = poses[person.get("name")]
                person["pose"] = bake.into_stature_range(pose)[0]  # as the bake predicts it
                if "mass_kg" not in person:  # from the height (the bake does the same)
                    person["mass_kg"] = retarget.mass_from_height(adapter.head_height(pose))
                    person["_auto_mass"] = True
                if isinstance(person["mass_kg"], (int, float)):  # as the bake predicts it
                    person["_mass"] = float(person["mass_kg"])
                    person["mass_kg"] = bake.in_mass_range(person["mass_kg"])
    return rigs


def _set_pushes(settings, ldp_scene, objects: dict, frame_start: int) -> None:
    fps = float(ldp_scene.fps)
    settings.pushes.clear()
    for push in ldp_scene.pushes:
        item = settings.pushes.add()
        item.name = f"Push {len(settings.pushes)}"
        item.target = objects[push.person]
        item.start_frame = frame_start + push.start_frame
        item.fps = fps
        if push.generalized is not None:
            item.kind = "GENERALIZED"
            for row in push.generalized:
                item.rows.add().value = [float(v) for v in row]
            continue
        item.duration_frames = push.duration_frames
        item.height_m = push.height_m
        if push.preset is not None:
            item.kind, item.preset, item.direction_deg = "PRESET", push.preset, push.direction_deg
        else:
            item.kind, item.force_N = "VECTOR", [float(v) for v in push.force_N]


def prepare_blend(
    data: dict, base_dir: Path, frame_start: int, blend_in=None, log=print, blend_back=None
):
    """Turn the scene file into Blender state (characters, pushes, rate, range)."""
    from ldp_core.errors import SceneError
    from ldp_core.scene import load_scene

    rigs = _resolve_armatures(data, frame_start, base_dir)
    auto_mass = {p["name"] for p in data["people"] if p.pop("_auto_mass", False)}
    masses = {p["name"]: p.pop("_mass") for p in data["people"] if "_mass" in p}
    ldp_scene = load_scene(data, base_dir=base_dir)
    context, scene = bpy.context, bpy.context.scene
    for person in ldp_scene.people:
        if person.name not in rigs and person.name in bpy.data.objects:
            raise SceneError(
                f"scene: person {person.name!r}: the .blend already has an object of that name; "
                "name the person differently or use 'armature'"
            )
    objects = dict(rigs)
    for obj in bake.characters(scene):
        if obj not in rigs.values():
            obj.ldp.is_character = False
    for person in ldp_scene.people:
        if person.name in rigs:
            obj = rigs[person.name]
            obj.ldp.is_character = True
            obj.ldp.mass_kg = 0.0 if person.name in auto_mass else masses[person.name]
        else:
            obj = rig.build_character(context, person.name, person.pose, person.mass_kg)
            log(f"created character '{obj.name}'")
        objects[person.name] = obj
    scene.render.fps, scene.render.fps_base = ldp_scene.fps, 1.0
    scene.frame_start, scene.frame_end = frame_start, frame_start + ldp_scene.frames - 1
    settings = scene.ldp
    settings.seed = ldp_scene.seed
    settings.use_friction = ldp_scene.friction is not None
    if ldp_scene.friction is not None:
        settings.friction = ldp_scene.friction
    _set_pushes(settings, ldp_scene, objects, frame_start)
    if blend_in is not None:
        settings.blend_in_frames = max(0, int(blend_in))
    if blend_back is not None:
        settings.blend_back_frames = max(0, int(blend_back))


def _progress(log):
    state = {"last": -10, "t0": time.perf_counter()}

    def report(fraction: float, stage: str) -> bool:
        percent = int(100 * fraction)
        if percent >= state["last"] + 10 or fraction >= 1.0:
            state["last"] = percent
            log(f"{stage} {percent:3d}% ({time.perf_counter() - state['t0']:.1f} s)")
        return True

    return report


def save_atomic(out: Path) -> None:
    """Save the open file to ``out`` via a temporary file in the same folder."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.{os.getpid()}.tmp.blend")
    try:
        bpy.ops.wm.save_as_mainfile(filepath=str(tmp), copy=True, check_existing=False)
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)


def open_input(blend: Path | None) -> None:
    """Open ``blend`` with its auto-run scripts off and without its UI, or an empty file."""
    if blend is None:
        bpy.ops.wm.read_homefile(use_empty=True)
    else:
        # A .blend from elsewhere must not run code: no auto-run scripts, no UI.
        bpy.ops.wm.open_mainfile(filepath=str(blend), load_ui=False, use_scripts=False)


def run(args: argparse.Namespace, log=print) -> Path:
    """Do the whole job; raises ``BakeBlendError`` or ``LDPError``."""
    scene_path, out = Path(args.scene), Path(args.out)
    if out.suffix != ".blend":
        raise BakeBlendError(f"--out must be a .blend file, got {out}")
    blend = Path(args.blend) if args.blend else None
    if blend is not None:
        if not blend.is_file():
            raise BakeBlendError(f"--blend file not found: {blend}")
        if out.resolve() == blend.resolve():
            raise BakeBlendError(f"--out {out} is the input file; write the result elsewhere")
    open_input(blend)
    data = _read_json(scene_path)
    log(f"add-on: {__package__}; scene: {scene_path}")
    prepare_blend(data, scene_path.resolve().parent, args.frame_start, args.blend_in, log,
                  args.blend_back)  # fmt: skip
    context = bpy.context
    summary = bake.bake(context.scene, runtime.predictor(context), _progress(log))
    log(summary)
    save_atomic(out)
    log(f"wrote {out}")
    return out


def main(argv: list[str], prog: str = COMMAND_ID) -> int:
    """Parse ``argv`` and bake; returns the exit status (0, or 2 with one error line)."""
    from ldp_core.errors import LDPError

    def log(text: str) -> None:
        print(f"[{prog}] {text}", flush=True)

    try:
        args = arguments(list(argv), prog)
    except _ParserExit as done:
        return done.status
    try:
        run(args, log)
    except (BakeBlendError, LDPError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr, flush=True)
        return 2
    return 0


def execute(argv: list[str]) -> int:
    """The ``ldp_bake`` command: ``argv`` is every argument after ``--command ldp_bake``."""
    return main(argv, COMMAND_ID)


def register() -> None:
    global _handle
    _handle = bpy.utils.register_cli_command(COMMAND_ID, execute)


def unregister() -> None:
    global _handle
    if _handle is not None:
        bpy.utils.unregister_cli_command(_handle)
        _handle = None
