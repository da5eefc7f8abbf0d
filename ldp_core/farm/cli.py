"""The ``ldp farm`` command group: ``submit`` (Flamenco) and ``commands`` (any farm).

``ldp farm submit --manager URL [--job-type ldp-bake] SCENES... --out DIR`` submits one
Flamenco job with one bake task per scene and follows it: progress on stderr, a summary on
stdout, exit status 0 when every bake completed and 2 (``FarmError``) when a task failed,
the Manager cannot be reached or refuses the job.

``ldp farm commands SCENES... --out DIR`` prints one self-contained ``sh`` command per
scene, for OpenCue ``cuecmd``, Tractor, Slurm job arrays or ``xargs -P`` (docs/FARM.md).

Both bake with ``blender -b --command ldp_bake`` by default (runner ``blender``: the workers
need only Blender with the extension installed); ``--runner blender-script`` or ``python``
run ``scripts/bake_blend.py`` of the checkout ``--ldp-root`` instead.

Both check the scene files first (``ldp_core.scene.check_scene_file``), so a broken scene is
refused here instead of failing on the farm.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..errors import SceneError
from .bake_tasks import (
    RUNNERS,
    SCRIPT_RUNNERS,
    BakeOptions,
    BakePlan,
    plan_bake_tasks,
    shell_command,
)
from .errors import FarmError

#: The checkout that holds this ``ldp_core`` (and ``scripts/bake_blend.py``).
LOCAL_ROOT = Path(__file__).resolve().parents[2]


def add_farm_parser(commands: argparse._SubParsersAction) -> None:
    """Register ``ldp farm {submit,commands}`` on the ``ldp`` sub-command list."""
    farm = commands.add_parser("farm", help="Batch-bake scene files on a render farm.")
    farm.set_defaults(farm_run=run_farm)
    verbs = farm.add_subparsers(dest="farm_command", required=True)

    submit = verbs.add_parser("submit", help="Submit one Flamenco job, one task per scene.")
    submit.add_argument("--manager", required=True, help="Flamenco Manager URL, http://host:8080.")
    submit.add_argument(
        "--job-type", default="ldp-bake", help="Job type name (ldp_bake.js; default: %(default)s)."
    )
    submit.add_argument("--name", help="Job name (default: ldp-bake of N scenes).")
    submit.add_argument("--priority", type=int, default=50, help="Job priority (default 50).")
    submit.add_argument(
        "--python-exe",
        help="With --runner python: the workers' Python with bpy (default {ldp_python}).",
    )
    submit.add_argument(
        "--poll-interval",
        type=float,
        default=5.0,
        help="Seconds between polls (default: %(default)s).",
    )
    submit.add_argument(
        "--timeout",
        type=float,
        help="Stop following after this many seconds (default: follow until the job ends).",
    )
    submit.add_argument("--no-wait", action="store_true", help="Submit and return at once.")

    lines = verbs.add_parser("commands", help="Print one shell command per scene (any farm).")
    lines.add_argument("--blender", default="blender", help="Blender executable (default blender).")
    lines.add_argument(
        "--python",
        default=sys.executable,
        help="With --runner python: Python with bpy (default: this Python, %(default)s).",
    )
    lines.add_argument(
        "--skip-existing",
        action="store_true",
        help="Skip a scene whose .blend is newer than the scene (and --blend).",
    )

    for verb in (submit, lines):
        verb.add_argument("scenes", nargs="+", metavar="SCENE.json", help="Scene files.")
        verb.add_argument("--out", required=True, help="Folder for the baked .blend files.")
        verb.add_argument("--blend", help="A .blend that every bake starts from.")
        verb.add_argument(
            "--frame-start", type=int, help="Blender frame of scene frame 0 (default: 1)."
        )
        verb.add_argument(
            "--runner",
            choices=RUNNERS,
            default="blender",
            help="blender (default): blender -b --command ldp_bake, Blender with the extension "
            "installed; blender-script: blender -P LDP_ROOT/scripts/bake_blend.py; python: a "
            "Python with bpy runs that script.",
        )
        verb.add_argument(
            "--ldp-root",
            help="With --runner blender-script or python: the ldp-push checkout as the farm "
            "sees it (default: this one).",
        )
        verb.add_argument(
            "--no-check",
            action="store_true",
            help="Do not load the scenes before "
            + ("submitting." if verb is submit else "printing the commands."),
        )


def run_farm(args: argparse.Namespace) -> int:
    """Run ``ldp farm submit`` or ``ldp farm commands``; returns the exit status."""
    if args.ldp_root is not None and args.runner not in SCRIPT_RUNNERS:
        raise FarmError(
            f"--ldp-root is only for --runner blender-script or python; runner "
            f"{args.runner!r} bakes with the installed extension (blender --command ldp_bake)"
        )
    ldp_root = ""
    if args.runner in SCRIPT_RUNNERS:
        ldp_root = args.ldp_root if args.ldp_root is not None else str(LOCAL_ROOT)
    if args.farm_command == "commands" and "{" in ldp_root + (args.blend or ""):
        raise FarmError("Flamenco variables such as {ldp_root} only work with ldp farm submit")
    if args.farm_command == "submit" and (args.poll_interval < 0 or (args.timeout or 0) < 0):
        raise FarmError("--poll-interval and --timeout must be >= 0 seconds")
    blend = _local_path(args.blend) if args.blend else None
    if blend and "{" not in blend and not os.path.isfile(blend):
        raise SceneError(f"--blend file not found: {args.blend!r}")
    plan = plan_bake_tasks(args.scenes, args.out, blend=blend)
    options = BakeOptions(
        ldp_root=_local_path(ldp_root) if ldp_root else "",
        runner=args.runner,
        blender=getattr(args, "blender", "blender"),
        python=getattr(args, "python", sys.executable),
        blend=blend,
        frame_start=args.frame_start,
    )
    _check_bake_script(options)
    if not args.no_check:
        _check_scenes(plan)
    if args.farm_command == "commands":
        for task in plan.tasks:
            print(shell_command(task, options, skip_existing=args.skip_existing))
        return 0
    return _submit(args, plan, options)


def _submit(args: argparse.Namespace, plan: BakePlan, options: BakeOptions) -> int:
    from .flamenco_api import ManagerClient
    from .flamenco_submit import follow_job, job_settings, outcome_error, submit_bake_job

    def log(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    client = ManagerClient(args.manager)
    name = args.name or f"ldp-bake of {len(plan.tasks)} scene{'s' * (len(plan.tasks) != 1)}"
    settings = job_settings(plan, options, python_exe=args.python_exe)
    job = submit_bake_job(client, args.job_type, name, settings, args.priority, log=log)
    if args.no_wait:
        print(f"job {job['id']} {job.get('status')}: {client.url}/app/jobs/{job['id']}")
        return 0
    outcome = follow_job(client, job["id"], args.poll_interval, args.timeout, log=log)
    if not outcome.succeeded:
        raise outcome_error(outcome, plan, client.url)
    print(f"job {job['id']} completed: {len(outcome.tasks)} scenes baked into {plan.out_dir}")
    return 0


def _local_path(path: str) -> str:
    """Absolute, unless the path starts from a Flamenco variable such as ``{farm}``."""
    return path if "{" in path else str(Path(path).resolve())


def _check_bake_script(options: BakeOptions) -> None:
    """The bake script must exist, unless the root is a Flamenco variable like {ldp_root}
    (only for the runners that run it)."""
    if options.runner not in SCRIPT_RUNNERS or "{" in options.ldp_root:
        return
    if not os.path.isfile(options.bake_script):
        raise FarmError(
            f"bake script not found at {options.bake_script}: --ldp-root must be the ldp-push "
            "checkout on shared storage (or a Flamenco variable such as {ldp_root})"
        )


def _check_scenes(plan: BakePlan) -> None:
    from ..scene import check_scene_file

    for task in plan.tasks:
        try:
            check_scene_file(task.scene)
        except SceneError as exc:
            raise SceneError(f"scene file {task.scene}: {exc}") from None
