"""One bake task per scene file, and the shell command that runs it (any farm, or none).

A batch bake turns scene JSON files into ``.blend`` files with the extension's command line
(``blender_addon/command.py``); a worker needs only Blender with the extension installed:

    blender -b --command ldp_bake --scene S.json --out O.blend [--blend IN.blend]
        [--frame-start F]                                          (runner "blender")
    blender -b --python-exit-code 1 -P ROOT/scripts/bake_blend.py -- --scene S.json ...
                                                (runner "blender-script", a checkout)
    python ROOT/scripts/bake_blend.py --scene S.json --out O.blend ...   (runner "python", bpy)

One scene is one task: a simulation runs in time order and is never split by frame range.
The output of ``SCENE_DIR/a/b.json`` is ``OUT_DIR/a/b.blend``, where ``SCENE_DIR`` is the
deepest folder that holds every scene. The task name is ``bake-a/b``; the Flamenco job type
``farm/flamenco/ldp_bake.js`` derives the same paths and names from the same settings.

Idempotency: a task may run again (a retry, on another worker). The bake writes its output
atomically and never over its input, and inference is deterministic, so a rerun writes the
same motion (not the same bytes: Blender's file writer does not reproduce them); a crash
leaves the previous file, never a partial one. ``shell_command(..., skip_existing=True)``
also skips a scene whose output is newer than the scene (and the input ``.blend``), for
resuming a plain ``xargs`` batch.

Safety: the input ``.blend`` is never given to Blender itself (that would open it with the
worker's auto-run setting before the bake starts); it goes to the bake as ``--blend``, which
opens it with auto-run scripts off (``use_scripts=False``), so a scene's embedded Python
never runs on a worker.

Standard library only: this module runs on submit hosts without numpy.
"""

from __future__ import annotations

import os
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from ..errors import SceneError

RUNNERS = ("blender", "blender-script", "python")
#: The runners that run ``scripts/bake_blend.py`` of a checkout (and so need ``ldp_root``).
SCRIPT_RUNNERS = ("blender-script", "python")
BAKE_SCRIPT = PurePosixPath("scripts") / "bake_blend.py"
#: The extension's command: ``blender -b --command ldp_bake ARGS``.
BAKE_COMMAND = "ldp_bake"


@dataclass(frozen=True)
class BakeOptions:
    """How each bake runs: the program, the checkout, and the optional bake arguments.

    ``runner``: ``"blender"`` (``blender -b --command ldp_bake``: Blender with the extension
    installed, no checkout), ``"blender-script"`` (``blender`` runs ``scripts/bake_blend.py``
    of ``ldp_root``) or ``"python"`` (``python`` is an interpreter with the ``bpy`` module
    that runs that script). ``ldp_root``: the ldp-push checkout as the machine running the
    bake sees it (only for the script runners). ``blend``: a ``.blend`` every bake starts
    from. ``frame_start``: the Blender frame of scene frame 0 (``None``: the bake's default).
    """

    ldp_root: str = ""
    runner: str = "blender"
    blender: str = "blender"
    python: str = sys.executable
    blend: str | None = None
    frame_start: int | None = None

    def __post_init__(self) -> None:
        if self.runner not in RUNNERS:
            raise SceneError(f"runner must be one of {RUNNERS}, got {self.runner!r}")
        if self.runner in SCRIPT_RUNNERS and not self.ldp_root:
            raise SceneError(f"runner {self.runner!r} needs ldp_root, the ldp-push checkout")

    @property
    def bake_script(self) -> str:
        """The path of ``scripts/bake_blend.py`` under ``ldp_root``."""
        return os.path.join(self.ldp_root, *BAKE_SCRIPT.parts)


@dataclass(frozen=True)
class BakeTask:
    """One scene to bake: ``name`` (``bake-<relative path without .json>``), the relative
    scene path (``/``-separated, under ``scene_dir``), and absolute ``scene``/``out`` paths."""

    name: str
    relative: str
    scene: str
    out: str


@dataclass(frozen=True)
class BakePlan:
    """The tasks of a batch and the two folders their relative paths are taken in."""

    scene_dir: str
    out_dir: str
    tasks: tuple[BakeTask, ...]


def plan_bake_tasks(
    scenes: list[str | os.PathLike], out_dir: str | os.PathLike, blend: str | None = None
) -> BakePlan:
    """Plan one task per scene file; raises ``SceneError`` naming the problem.

    Checks that every scene is an existing ``.json`` file, that no two scenes bake to the
    same output and that no output would overwrite ``blend``. Paths become absolute.
    """
    if not scenes:
        raise SceneError("no scene files given: expected at least one SCENE.json")
    paths = [Path(scene).resolve() for scene in scenes]
    for given, path in zip(scenes, paths, strict=True):
        if path.suffix != ".json":
            raise SceneError(f"scene file must end in .json, got {os.fspath(given)!r}")
        if not path.is_file():
            raise SceneError(f"scene file not found: {os.fspath(given)!r}")
    scene_dir = Path(os.path.commonpath([path.parent for path in paths]))
    out_root = Path(out_dir).resolve()
    blend_path = Path(blend).resolve() if blend else None
    tasks: list[BakeTask] = []
    by_output: dict[Path, str] = {}
    for path in paths:
        relative = PurePosixPath(path.relative_to(scene_dir).as_posix())
        out = out_root.joinpath(*relative.with_suffix(".blend").parts)
        if out in by_output:
            raise SceneError(
                f"scenes {by_output[out]!r} and {str(relative)!r} would both bake to {out}"
            )
        if out == blend_path:
            raise SceneError(f"scene {str(relative)!r} would bake over its input blend {blend}")
        by_output[out] = str(relative)
        name = "bake-" + str(relative.with_suffix(""))
        tasks.append(BakeTask(name=name, relative=str(relative), scene=str(path), out=str(out)))
    return BakePlan(scene_dir=str(scene_dir), out_dir=str(out_root), tasks=tuple(tasks))


def bake_arguments(task: BakeTask, options: BakeOptions) -> list[str]:
    """The arguments of the bake itself (after ``--command ldp_bake`` or the script)."""
    args = ["--scene", task.scene, "--out", task.out]
    if options.blend:
        args += ["--blend", options.blend]
    if options.frame_start is not None:
        args += ["--frame-start", str(options.frame_start)]
    return args


def bake_argv(task: BakeTask, options: BakeOptions) -> list[str]:
    """The full command line of one bake, program first."""
    if options.runner == "python":
        return [options.python, options.bake_script, *bake_arguments(task, options)]
    if options.runner == "blender":
        return [options.blender, "-b", "--command", BAKE_COMMAND, *bake_arguments(task, options)]
    return [
        options.blender,
        "-b",
        "--python-exit-code",
        "1",
        "-P",
        options.bake_script,
        "--",
        *bake_arguments(task, options),
    ]


def shell_command(task: BakeTask, options: BakeOptions, skip_existing: bool = False) -> str:
    """One self-contained POSIX ``sh`` line: make the output folder, then bake.

    Absolute paths and quoting make the line runnable from any working directory by
    ``sh -c``. With ``skip_existing`` the bake is skipped when the output is newer than the
    scene and the input blend (``test -nt``).
    """
    quote = shlex.quote
    bake = f"mkdir -p {quote(os.path.dirname(task.out))} && " + shlex.join(bake_argv(task, options))
    if not skip_existing:
        return bake
    inputs = [task.scene] + ([options.blend] if options.blend else [])
    fresh = " && ".join(f"[ {quote(task.out)} -nt {quote(path)} ]" for path in inputs)
    return f"{{ {fresh}; }} || {{ {bake}; }}"
