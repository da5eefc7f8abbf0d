"""A small client of the Flamenco Manager REST API (v3), standard library only.

The calls the submitter needs, as Flamenco's OpenAPI document describes them:
``GET /api/v3/version`` (``FlamencoVersion``: ``name``, ``version``, ``shortversion``,
``git``), ``GET /api/v3/jobs/types`` (``{"job_types": [AvailableJobType]}``, each with its
``etag``), ``POST /api/v3/jobs`` (a ``SubmittedJob``; answers the ``Job``, or 412 when the
``type_etag`` no longer matches the job type), ``GET /api/v3/jobs/{id}`` (the ``Job`` with
its ``status``) and ``GET /api/v3/jobs/{id}/tasks`` (``{"tasks": [TaskSummary]}``, each with
``name`` and its own ``status``). Errors come as ``{"code": int, "message": str}``; 503
means the database is busy and carries ``Retry-After``.

Every failure becomes a ``FarmError`` that names the Manager URL and what went wrong.

Authentication: Flamenco Manager 3.x has none for clients. Its OpenAPI document declares one
security scheme, ``worker_auth`` (HTTP Basic with a worker's id and registration secret), and
only on the worker endpoints; job types, job submission and job status are open to anyone
who can reach the Manager. For a Manager behind a reverse proxy that asks for HTTP Basic
authentication, ``http://user:password@host:port`` works: the credentials are sent as an
``Authorization`` header, only to that host (redirects are refused), and never printed —
every message shows the URL without them. A URL with a query or a fragment is refused.
"""

from __future__ import annotations

import base64
import json
import socket
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Callable

from .errors import FarmError

#: The most seconds to wait on a 503 ``Retry-After`` before asking again.
MAX_RETRY_AFTER_S = 30.0


class ManagerHTTPError(FarmError):
    """The Manager answered with an HTTP error status (``status``, its ``message``)."""

    def __init__(self, text: str, status: int, message: str):
        super().__init__(text)
        self.status = status
        self.message = message


class ManagerClient:
    """Talks JSON to one Flamenco Manager at ``url`` (``http://host:port``).

    ``timeout_s``: socket timeout of one request in s. ``busy_retries``: how many times a
    GET answered 503 (database busy) is asked again after its ``Retry-After``.
    """

    def __init__(
        self,
        url: str,
        timeout_s: float = 30.0,
        busy_retries: int = 3,
        sleep: Callable[[float], None] = time.sleep,
    ):
        try:
            parsed = urllib.parse.urlsplit(url)
            parsed.port  # noqa: B018 - raises ValueError on a bad port
        except ValueError:
            parsed = None
        if parsed is None or parsed.scheme not in ("http", "https") or not parsed.hostname:
            raise FarmError(
                "--manager must be an http(s) URL such as http://manager:8080, got "
                f"{redact_url(url)!r}"
            )
        if parsed.query or parsed.fragment:
            raise FarmError(
                f"--manager {redact_url(url)}: a Flamenco Manager URL has no query or "
                "fragment (Flamenco takes no tokens; see docs/FARM.md, authentication)"
            )
        host = parsed.hostname if ":" not in parsed.hostname else f"[{parsed.hostname}]"
        netloc = host if parsed.port is None else f"{host}:{parsed.port}"
        #: The Manager's URL without credentials: what every message shows.
        self.url = urllib.parse.urlunsplit((parsed.scheme, netloc, parsed.path, "", "")).rstrip("/")
        self._auth = None
        if parsed.username is not None or parsed.password is not None:
            user = urllib.parse.unquote(parsed.username or "")
            password = urllib.parse.unquote(parsed.password or "")
            token = base64.b64encode(f"{user}:{password}".encode()).decode("ascii")
            self._auth = f"Basic {token}"
        self._opener = urllib.request.build_opener(_NoRedirect)
        self.timeout_s = timeout_s
        self.busy_retries = busy_retries
        self._sleep = sleep

    def version(self) -> dict:
        """``GET /api/v3/version``; checks that the answer is a Flamenco version object."""
        try:
            payload = self._request("GET", "/api/v3/version")
        except ManagerHTTPError as exc:
            if exc.status != 404:
                raise
            raise FarmError(
                f"{self.url} does not look like a Flamenco Manager: GET /api/v3/version "
                f"answered HTTP 404 ({exc.message})"
            ) from None
        if not isinstance(payload, dict) or not {"name", "version"} <= payload.keys():
            raise FarmError(
                f"{self.url} does not look like a Flamenco Manager: GET /api/v3/version "
                f"answered {_preview(payload)}, expected an object with 'name' and 'version'"
            )
        return payload

    def job_types(self) -> list[dict]:
        """``GET /api/v3/jobs/types``: the Manager's job types with settings and etags."""
        payload = self._request("GET", "/api/v3/jobs/types")
        types = payload.get("job_types") if isinstance(payload, dict) else None
        if not isinstance(types, list):
            raise FarmError(
                f"GET {self.url}/api/v3/jobs/types answered {_preview(payload)}, "
                "expected an object with a 'job_types' list"
            )
        return types

    def submit_job(self, job: dict) -> dict:
        """``POST /api/v3/jobs``: the compiled ``Job`` (with ``id`` and ``status``)."""
        payload = self._request("POST", "/api/v3/jobs", job)
        if not isinstance(payload, dict) or "id" not in payload:
            raise FarmError(
                f"POST {self.url}/api/v3/jobs answered {_preview(payload)}, expected a job"
            )
        return payload

    def job(self, job_id: str) -> dict:
        """``GET /api/v3/jobs/{id}``: the job with its current ``status``."""
        payload = self._request("GET", f"/api/v3/jobs/{urllib.parse.quote(job_id)}")
        if not isinstance(payload, dict) or "status" not in payload:
            raise FarmError(f"job {job_id} on {self.url}: unexpected answer {_preview(payload)}")
        return payload

    def job_tasks(self, job_id: str) -> list[dict]:
        """``GET /api/v3/jobs/{id}/tasks``: one summary per task (``name``, ``status``, ...)."""
        payload = self._request("GET", f"/api/v3/jobs/{urllib.parse.quote(job_id)}/tasks")
        tasks = payload.get("tasks") if isinstance(payload, dict) else None
        if not isinstance(tasks, list):
            raise FarmError(
                f"tasks of job {job_id} on {self.url}: unexpected answer {_preview(payload)}"
            )
        return tasks

    def _request(self, method: str, path: str, body: dict | None = None):
        data = None if body is None else json.dumps(body).encode("utf-8")
        headers = {"Accept": "application/json"}
        if self._auth is not None:
            headers["Authorization"] = self._auth
        if data is not None:
            headers["Content-Type"] = "application/json"
        attempts = 1 + (self.busy_retries if method == "GET" else 0)
        for attempt in range(attempts):
            request = urllib.request.Request(self.url + path, data, headers, method=method)
            try:
                with self._opener.open(request, timeout=self.timeout_s) as response:
                    raw = response.read()
            except urllib.error.HTTPError as exc:
                status, message = exc.code, _error_message(exc)
                if 300 <= status < 400:
                    message = (
                        f"a redirect to {redact_url(exc.headers.get('Location', '?'))}; "
                        "give --manager the Manager's own URL"
                    )
                if status == 503 and attempt + 1 < attempts:
                    self._sleep(_retry_after(exc))
                    continue
                text = f"{method} {self.url}{path} failed with HTTP {status}: {message}"
                raise ManagerHTTPError(text, status, message) from None
            except (urllib.error.URLError, OSError) as exc:
                reason = exc.reason if isinstance(exc, urllib.error.URLError) else exc
                if isinstance(reason, socket.timeout | TimeoutError):
                    reason = f"no answer within {self.timeout_s:g} s"
                text = f"cannot reach the Flamenco Manager at {self.url}: {reason}"
                raise FarmError(text) from None
            try:
                return json.loads(raw) if raw.strip() else None
            except ValueError:
                raise FarmError(
                    f"{method} {self.url}{path} answered something that is not JSON: "
                    f"{raw[:80]!r}; is this a Flamenco Manager?"
                ) from None
        raise AssertionError("unreachable: the last attempt returns or raises")


class _NoRedirect(urllib.request.HTTPRedirectHandler):
    """Refuse redirects: they could carry the credentials to another host."""

    def redirect_request(self, req, fp, code, msg, headers, newurl):
        return None


def redact_url(url: str) -> str:
    """``url`` with any ``user:password@`` replaced by ``***@`` and any query or fragment
    replaced by ``?***`` (for messages)."""
    try:
        parsed = urllib.parse.urlsplit(str(url))
    except ValueError:
        return "<an unparsable URL>"
    netloc = parsed.netloc
    if "@" in netloc:
        netloc = "***@" + netloc.rsplit("@", 1)[1]
    tail = "?***" if parsed.query or parsed.fragment else ""
    return urllib.parse.urlunsplit((parsed.scheme, netloc, parsed.path, "", "")) + tail


def _error_message(exc: urllib.error.HTTPError) -> str:
    """The ``message`` of Flamenco's ``Error`` body, else the HTTP reason."""
    try:
        payload = json.loads(exc.read() or b"null")
    except (ValueError, OSError):
        payload = None
    if isinstance(payload, dict) and isinstance(payload.get("message"), str):
        return payload["message"]
    return str(exc.reason)


def _retry_after(exc: urllib.error.HTTPError) -> float:
    try:
        seconds = float(exc.headers.get("Retry-After", "1"))
    except ValueError:
        seconds = 1.0
    return min(max(seconds, 0.0), MAX_RETRY_AFTER_S)


def _preview(payload) -> str:
    text = json.dumps(payload)
    return text if len(text) <= 120 else text[:117] + "..."
