"""Submit a batch bake to Flamenco as one ``ldp-bake`` job and follow it to the end.

Steps (``submit_bake_job``, then ``follow_job``):

1. ``GET /api/v3/version``: the URL really is a Flamenco Manager.
2. ``GET /api/v3/jobs/types``: the job type exists (``farm/flamenco/ldp_bake.js`` is
   installed), its settings are the ones this submitter fills, and its ``etag``.
3. ``POST /api/v3/jobs`` with ``name``, ``type``, ``priority``, ``submitter_platform``,
   ``settings`` and ``type_etag``. The Manager compiles one task per scene, and refuses the
   job with 412 when the job type changed after step 2 (a stale etag).
4. Poll ``GET /api/v3/jobs/{id}`` and ``/tasks`` until nothing is left to run.

When the job ends: Flamenco fails a job once 10 % or more of its tasks have failed (and
cancels the rest), but keeps a job with fewer failures ``active`` so that those tasks can
be requeued. The submitter therefore stops when the job is ``completed``, ``failed``,
``canceled`` or ``paused`` (by someone in the web interface), *or* when every task is
``completed``, ``failed`` or ``canceled``; a ``soft-failed`` task is still being retried on
another worker.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

from .bake_tasks import SCRIPT_RUNNERS, BakeOptions, BakePlan
from .errors import FarmError
from .flamenco_api import ManagerClient, ManagerHTTPError

FINAL_JOB_STATUSES = frozenset({"completed", "failed", "canceled", "paused"})
FINAL_TASK_STATUSES = frozenset({"completed", "failed", "canceled"})


@dataclass(frozen=True)
class JobOutcome:
    """The state of a job when the submitter stopped following it.

    ``tasks``: ``{task name: status}`` as the Manager reported them last.
    """

    job_id: str
    status: str
    tasks: dict[str, str]

    def names_in(self, status: str) -> list[str]:
        """The names of the tasks whose last status is ``status``."""
        return [name for name, task_status in self.tasks.items() if task_status == status]

    @property
    def succeeded(self) -> bool:
        """Every task completed."""
        return bool(self.tasks) and all(s == "completed" for s in self.tasks.values())


def submitter_platform() -> str:
    """This machine's platform as Go's ``runtime.GOOS`` spells it (two-way variables)."""
    if sys.platform.startswith("win"):
        return "windows"
    if sys.platform.startswith("linux"):
        return "linux"
    return sys.platform


def job_settings(plan: BakePlan, options: BakeOptions, python_exe: str | None = None) -> dict:
    """The ``ldp-bake`` job settings for a plan (paths as this submitter sees them)."""
    settings = {
        "scene_dir": plan.scene_dir,
        "scenes": json.dumps([task.relative for task in plan.tasks]),
        "out_dir": plan.out_dir,
        "runner": options.runner,
    }
    if options.runner in SCRIPT_RUNNERS:
        settings["ldp_root"] = options.ldp_root
    if options.blend:
        settings["blend"] = options.blend
    if options.frame_start is not None:
        settings["frame_start"] = options.frame_start
    if options.runner == "python":
        settings["python_exe"] = python_exe or "{ldp_python}"
    return settings


def find_job_type(types: list[dict], name: str, manager_url: str) -> dict:
    """The job type called ``name``; ``FarmError`` listing the ones the Manager has."""
    for job_type in types:
        if isinstance(job_type, dict) and job_type.get("name") == name:
            if not isinstance(job_type.get("etag"), str) or not job_type["etag"]:
                raise FarmError(f"job type {name!r} on {manager_url} has no etag")
            return job_type
    found = ", ".join(sorted(str(t.get("name")) for t in types if isinstance(t, dict))) or "none"
    raise FarmError(
        f"the Flamenco Manager at {manager_url} has no job type {name!r} (it has: {found}); "
        "copy farm/flamenco/ldp_bake.js into the scripts/ folder next to flamenco-manager "
        "and restart the Manager"
    )


def check_settings(job_type: dict, settings: dict) -> None:
    """Refuse to submit when the installed job type expects other settings than we send."""
    declared = job_type.get("settings") or []
    keys = {s.get("key") for s in declared if isinstance(s, dict)}
    required = {s.get("key") for s in declared if isinstance(s, dict) and s.get("required")}
    unknown = sorted(set(settings) - keys)
    missing = sorted(required - set(settings))
    if unknown or missing:
        raise FarmError(
            f"job type {job_type.get('name')!r} on the Manager does not match this submitter "
            f"(settings it lacks: {unknown or 'none'}; required settings not sent: "
            f"{missing or 'none'}); install this checkout's farm/flamenco/ldp_bake.js"
        )


def submit_bake_job(
    client: ManagerClient,
    job_type_name: str,
    name: str,
    settings: dict,
    priority: int = 50,
    log: Callable[[str], None] = print,
) -> dict:
    """Steps 1-3: check the Manager and the job type, then submit; returns the ``Job``."""
    version = client.version()
    log(f"Flamenco Manager {version.get('name')!r} {version.get('version')} at {client.url}")
    job_type = find_job_type(client.job_types(), job_type_name, client.url)
    check_settings(job_type, settings)
    body = {
        "name": name,
        "type": job_type_name,
        "priority": priority,
        "submitter_platform": submitter_platform(),
        "settings": settings,
        "type_etag": job_type["etag"],
        "metadata": {"ldp.tool": "ldp farm submit"},
    }
    try:
        job = client.submit_job(body)
    except ManagerHTTPError as exc:
        if exc.status == 412:
            raise FarmError(
                f"the Manager refused the job: job type {job_type_name!r} changed after it was "
                f"read (stale type_etag {job_type['etag']!r}: {exc.message}); submit again, "
                "and check that the Manager's scripts/ldp_bake.js is this checkout's"
            ) from None
        raise
    log(f"submitted job {job['id']} {name!r}: {job.get('status')}")
    return job


def follow_job(
    client: ManagerClient,
    job_id: str,
    poll_interval_s: float = 5.0,
    timeout_s: float | None = None,
    log: Callable[[str], None] = print,
    sleep: Callable[[float], None] = time.sleep,
    clock: Callable[[], float] = time.monotonic,
) -> JobOutcome:
    """Step 4: poll until nothing is left to run; logs every status change.

    Raises ``FarmError`` after ``timeout_s`` seconds (the job keeps running on the farm).
    """
    started = clock()
    seen: dict[str, str] = {}
    job_status = None
    while True:
        job = client.job(job_id)
        tasks = {task["name"]: task["status"] for task in client.job_tasks(job_id)}
        if job["status"] != job_status:
            job_status = job["status"]
            log(f"job {job_id}: {job_status}")
        for task_name, status in tasks.items():
            if seen.get(task_name) != status:
                log(f"  {task_name}: {status}")
        seen = tasks
        everything_ran = bool(tasks) and set(tasks.values()) <= FINAL_TASK_STATUSES
        if job_status in FINAL_JOB_STATUSES or everything_ran:
            return JobOutcome(job_id=job_id, status=job_status, tasks=tasks)
        if timeout_s is not None and clock() - started > timeout_s:
            raise FarmError(
                f"job {job_id} is still {job_status} after {timeout_s:g} s; it keeps running "
                f"on the farm: {client.url}/app/jobs/{job_id}"
            )
        sleep(poll_interval_s)


def outcome_error(outcome: JobOutcome, plan: BakePlan, manager_url: str) -> FarmError:
    """The error for a job that did not complete: failed tasks by name and scene."""
    scenes = {task.name: task.scene for task in plan.tasks}
    failed = outcome.names_in("failed")
    canceled = outcome.names_in("canceled")
    parts = []
    if failed:
        named = ", ".join(f"{n} (scene {scenes.get(n, '?')})" for n in failed)
        parts.append(f"{len(failed)} of {len(outcome.tasks)} bake tasks failed: {named}")
    if canceled:
        parts.append(f"{len(canceled)} canceled: {', '.join(canceled)}")
    if not parts:
        parts.append(f"tasks: {outcome.tasks}")
    return FarmError(
        f"job {outcome.job_id} ended {outcome.status}: "
        + "; ".join(parts)
        + f". Task logs: {manager_url}/app/jobs/{outcome.job_id}"
    )
