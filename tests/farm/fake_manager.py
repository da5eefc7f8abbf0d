"""A stand-in Flamenco Manager on 127.0.0.1 for the submitter tests.

It answers the calls of Flamenco's OpenAPI document that the submitter uses, and behaves
as Flamenco documents it:

* ``GET /api/v3/version`` -> ``FlamencoVersion``; ``GET /api/v3/jobs/types`` ->
  ``{"job_types": [...]}`` with an etag per type (SHA-1 of the type's JSON, as Flamenco does).
* ``POST /api/v3/jobs``: 400 ``Error`` without ``name``/``type``/``priority``/
  ``submitter_platform`` or for an unknown type; 412 when ``type_etag`` is given and differs
  from the type's current etag. Otherwise the job is compiled into tasks and starts
  ``queued``, and every task starts ``queued``.
* One simulated worker: each ``GET /api/v3/jobs/{id}`` moves the job on by one step (the
  next queued task becomes ``active``; an active task becomes ``completed``, or
  ``soft-failed`` and later ``failed`` for names in ``fail``; ``flaky`` names soft-fail once
  and then complete). The job becomes ``active`` when work starts, ``completed`` when every
  task is, and ``failed`` once 10 % or more of its tasks failed, which cancels the rest;
  with fewer failures it stays ``active``.
* ``GET /api/v3/jobs/{id}/tasks`` -> ``{"tasks": [TaskSummary]}``; unknown job -> 404.
* ``busy_polls``: that many job polls are answered 503 with ``Retry-After: 0`` first.
"""

from __future__ import annotations

import hashlib
import json
import threading
import uuid
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

#: The ``ldp-bake`` job type as ``farm/flamenco/ldp_bake.js`` declares it
#: (``tests/farm/test_flamenco_job_type.py`` checks that the two agree).
LDP_BAKE_SETTINGS = [
    {"key": "scene_dir", "type": "string", "subtype": "dir_path", "required": True},
    {"key": "scenes", "type": "string", "required": True},
    {"key": "out_dir", "type": "string", "subtype": "dir_path", "required": True},
    {"key": "ldp_root", "type": "string", "subtype": "dir_path", "required": False},
    {"key": "blend", "type": "string", "subtype": "file_path", "required": False},
    {"key": "frame_start", "type": "int32", "required": False},
    {"key": "runner", "type": "string", "required": True},
    {"key": "python_exe", "type": "string", "required": False},
]
FAIL_JOB_PERCENTAGE = 10


def task_names_from_scenes(settings: dict) -> list[str]:
    """The stand-in compiler: one task ``bake-<scene without .json>`` per listed scene."""
    return ["bake-" + name.removesuffix(".json") for name in json.loads(settings["scenes"])]


def etag_of(job_type: dict) -> str:
    body = {k: v for k, v in job_type.items() if k != "etag"}
    return hashlib.sha1(json.dumps(body, sort_keys=True).encode()).hexdigest()


class FakeManager:
    """Start with ``with FakeManager(...) as manager:``; ``manager.url`` is its address."""

    def __init__(
        self,
        compile_job: Callable[[dict], list[str]] = task_names_from_scenes,
        fail: frozenset[str] = frozenset(),
        flaky: frozenset[str] = frozenset(),
        busy_polls: int = 0,
        stale_after_listing: bool = False,
        job_types: list[dict] | None = None,
    ):
        if job_types is None:
            job_types = [{"name": "ldp-bake", "label": "LDP Bake", "settings": LDP_BAKE_SETTINGS}]
        self.job_types = [dict(t, etag=etag_of(t)) for t in job_types]
        self.compile_job = compile_job
        self.fail = fail
        self.flaky = flaky
        self.busy_polls = busy_polls
        self.stale_after_listing = stale_after_listing
        self.jobs: dict[str, dict] = {}
        self.tasks: dict[str, list[dict]] = {}
        self.requests: list[tuple[str, str, object]] = []
        self.submitted_statuses: list[str] = []
        self._lock = threading.Lock()
        self._server = ThreadingHTTPServer(("127.0.0.1", 0), self._handler_class())
        self._thread = threading.Thread(
            target=self._server.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True
        )

    @property
    def url(self) -> str:
        host, port = self._server.server_address[:2]
        return f"http://{host}:{port}"

    def __enter__(self) -> FakeManager:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(timeout=5)

    # -- the API -----------------------------------------------------------------------

    def handle(self, method: str, path: str, body) -> tuple[int, object, dict]:
        with self._lock:
            self.requests.append((method, path, body))
            parts = path.strip("/").split("/")
            if method == "GET" and path == "/api/v3/version":
                version = {"version": "3.9", "shortversion": "3.9", "name": "stand-in", "git": ""}
                return 200, version, {}
            if method == "GET" and path == "/api/v3/jobs/types":
                listing = {"job_types": [dict(t) for t in self.job_types]}
                if self.stale_after_listing:
                    for job_type in self.job_types:
                        job_type["etag"] = etag_of(dict(job_type, label="changed"))
                return 200, listing, {}
            if method == "POST" and path == "/api/v3/jobs":
                return self._submit(body)
            if method == "GET" and parts[:3] == ["api", "v3", "jobs"] and len(parts) in (4, 5):
                job = self.jobs.get(parts[3])
                if job is None:
                    return 404, {"code": 404, "message": f"no such job: {parts[3]}"}, {}
                if len(parts) == 5 and parts[4] == "tasks":
                    summaries = [
                        {k: v for k, v in t.items() if not k.startswith("_")}
                        for t in self.tasks[job["id"]]
                    ]
                    return 200, {"tasks": summaries}, {}
                if len(parts) == 4:
                    if self.busy_polls > 0:
                        self.busy_polls -= 1
                        busy = {"code": 503, "message": "database busy"}
                        return 503, busy, {"Retry-After": "0"}
                    self._advance(job)
                    return 200, dict(job), {}
            return 404, {"code": 404, "message": f"no route {method} {path}"}, {}

    def _submit(self, body) -> tuple[int, object, dict]:
        missing = [k for k in ("name", "type", "priority", "submitter_platform") if k not in body]
        if missing:
            return 400, {"code": 400, "message": f"invalid format: missing {missing}"}, {}
        job_type = next((t for t in self.job_types if t["name"] == body["type"]), None)
        if job_type is None:
            return 400, {"code": 400, "message": "job type unknown"}, {}
        if body.get("type_etag") and body["type_etag"] != job_type["etag"]:
            message = "rejecting job because its settings are outdated, refresh the job type"
            return 412, {"code": 412, "message": message}, {}
        try:
            names = self.compile_job(body.get("settings") or {})
        except Exception as exc:  # the Manager answers a failed compilation with 400
            return 400, {"code": 400, "message": str(exc)}, {}
        job_id = str(uuid.uuid4())
        job = dict(body, id=job_id, status="queued", activity="", steps_completed=0)
        job.update(steps_total=len(names), created="2024-01-01T00:00:00Z")
        job["updated"] = job["created"]
        self.jobs[job_id] = job
        self.tasks[job_id] = [
            {"id": str(uuid.uuid4()), "name": name, "status": "queued", "index_in_job": i}
            | {"priority": 50, "task_type": "blender", "steps_completed": 0, "steps_total": 1}
            | {"updated": job["created"], "_failures": 0}
            for i, name in enumerate(names)
        ]
        self.submitted_statuses.append(job["status"])
        return 200, dict(job), {}

    def _advance(self, job: dict) -> None:
        tasks = self.tasks[job["id"]]
        if job["status"] in ("completed", "failed", "canceled"):
            return
        active = [t for t in tasks if t["status"] == "active"]
        if active:
            task = active[0]
            gives_up = task["name"] in self.fail and task["_failures"] >= 1
            if task["name"] in self.fail or (task["name"] in self.flaky and task["_failures"] == 0):
                task["_failures"] += 1
                task["status"] = "failed" if gives_up else "soft-failed"
            else:
                task["status"] = "completed"
        else:
            waiting = [t for t in tasks if t["status"] in ("queued", "soft-failed")]
            if waiting:
                waiting[0]["status"] = "active"
        failed = sum(t["status"] == "failed" for t in tasks)
        if failed and failed * 100 // len(tasks) >= FAIL_JOB_PERCENTAGE:
            job["status"] = "failed"
            for task in tasks:
                if task["status"] not in ("completed", "failed"):
                    task["status"] = "canceled"
        elif all(t["status"] == "completed" for t in tasks):
            job["status"] = "completed"
        else:
            job["status"] = "active"

    def _handler_class(self):
        manager = self

        class Handler(BaseHTTPRequestHandler):
            def _answer(self, method: str) -> None:
                length = int(self.headers.get("Content-Length") or 0)
                body = json.loads(self.rfile.read(length)) if length else None
                status, payload, headers = manager.handle(method, self.path, body)
                data = json.dumps(payload).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                for key, value in headers.items():
                    self.send_header(key, value)
                self.end_headers()
                self.wfile.write(data)

            def do_GET(self) -> None:  # noqa: N802 (http.server's naming)
                self._answer("GET")

            def do_POST(self) -> None:  # noqa: N802
                self._answer("POST")

            def log_message(self, *args) -> None:
                pass

        return Handler
