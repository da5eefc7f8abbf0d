"""``ldp farm submit`` against a stand-in Flamenco Manager on 127.0.0.1 (fake_manager.py)."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from http.server import HTTPServer, SimpleHTTPRequestHandler
from threading import Thread

import pytest
from fake_manager import FakeManager
from farm_paths import JOB_SCRIPT, SANDBOX

from ldp_core.cli import main


def submit(manager_url: str, scenes: list[str], out: str, *extra: str) -> list[str]:
    """``ldp farm submit`` arguments; the default runner needs no checkout (``--ldp-root``)."""
    return [
        "farm",
        "submit",
        "--manager",
        manager_url,
        "--job-type",
        "ldp-bake",
        *scenes,
        "--out",
        out,
        "--poll-interval",
        "0",
        "--timeout",  # a regression must fail, not hang; tests that time out override it
        "60",
        *extra,
    ]


def submitted_body(manager: FakeManager) -> dict:
    (body,) = [body for method, path, body in manager.requests if method == "POST"]
    return body


def test_all_tasks_complete(write_scenes, tmp_path, capsys):
    scenes = write_scenes(["a.json", "crowd/b.json", "crowd/c.json"])
    with FakeManager() as manager:
        status = main(submit(manager.url, scenes, str(tmp_path / "out")))
    out, err = capsys.readouterr()
    assert status == 0, err
    assert manager.submitted_statuses == ["queued"]
    body = submitted_body(manager)
    assert body["type"] == "ldp-bake" and body["priority"] == 50
    assert body["name"] == "ldp-bake of 3 scenes"
    goos = {"linux": "linux", "win32": "windows", "darwin": "darwin"}
    assert body["submitter_platform"] == goos.get(sys.platform, sys.platform)
    assert body["type_etag"] == manager.job_types[0]["etag"]
    assert body["settings"] == {
        "scene_dir": str(tmp_path / "scenes"),
        "scenes": json.dumps(["a.json", "crowd/b.json", "crowd/c.json"]),
        "out_dir": str(tmp_path / "out"),
        "runner": "blender",
    }
    (job_id,) = manager.jobs
    assert [t["status"] for t in manager.tasks[job_id]] == ["completed"] * 3
    assert f"job {job_id} completed: 3 scenes baked into {tmp_path / 'out'}" in out
    assert "bake-crowd/b: active" in err and "bake-crowd/b: completed" in err
    # The order of the calls is the documented one: version, job types, submit, polls.
    paths = [path for _, path, _ in manager.requests]
    assert paths[:3] == ["/api/v3/version", "/api/v3/jobs/types", "/api/v3/jobs"]


def test_failed_task_is_reported_by_name(write_scenes, tmp_path, capsys):
    scenes = write_scenes(["a.json", "b.json", "c.json"])
    with FakeManager(fail=frozenset({"bake-b"})) as manager:
        status = main(submit(manager.url, scenes, str(tmp_path / "out")))
    err = capsys.readouterr().err
    (job_id,) = manager.jobs
    assert status == 2
    assert manager.jobs[job_id]["status"] == "failed"  # 1 of 3 is over Flamenco's 10 %
    assert "bake-b: soft-failed" in err  # the first failure is retried
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"ldp: error: job {job_id} ended failed: 1 of 3 bake tasks failed: ")
    assert f"bake-b (scene {tmp_path / 'scenes' / 'b.json'})" in last
    assert "1 canceled: bake-c" in last
    assert f"{manager.url}/app/jobs/{job_id}" in last


def test_few_failures_keep_the_job_active_but_the_submitter_stops(write_scenes, tmp_path, capsys):
    """Below 10 % failed tasks Flamenco leaves the job active; every task has ended."""
    scenes = write_scenes([f"s{i:02d}.json" for i in range(12)])
    with FakeManager(fail=frozenset({"bake-s04"})) as manager:
        status = main(submit(manager.url, scenes, str(tmp_path / "out")))
    err = capsys.readouterr().err
    (job_id,) = manager.jobs
    assert status == 2
    assert manager.jobs[job_id]["status"] == "active"
    statuses = [t["status"] for t in manager.tasks[job_id]]
    assert statuses.count("completed") == 11 and statuses[4] == "failed"
    assert "ended active: 1 of 12 bake tasks failed: bake-s04 (scene" in err


def test_soft_failed_task_retried_elsewhere_completes(write_scenes, tmp_path, capsys):
    scenes = write_scenes(["a.json", "b.json"])
    with FakeManager(flaky=frozenset({"bake-a"})) as manager:
        status = main(submit(manager.url, scenes, str(tmp_path / "out")))
    err = capsys.readouterr().err
    assert status == 0, err
    assert "bake-a: soft-failed" in err and "bake-a: completed" in err


def test_stale_type_etag_is_refused(write_scenes, tmp_path, capsys):
    scenes = write_scenes(["a.json"])
    with FakeManager(stale_after_listing=True) as manager:
        status = main(submit(manager.url, scenes, str(tmp_path / "out")))
    err = capsys.readouterr().err
    assert status == 2
    assert manager.jobs == {}
    assert "refused the job" in err and "stale type_etag" in err


def test_missing_job_type_names_the_scripts_folder(write_scenes, tmp_path, capsys):
    scenes = write_scenes(["a.json"])
    other = [{"name": "simple-blender-render", "label": "Render", "settings": []}]
    with FakeManager(job_types=other) as manager:
        status = main(submit(manager.url, scenes, str(tmp_path / "out")))
    err = capsys.readouterr().err
    assert status == 2
    assert "has no job type 'ldp-bake' (it has: simple-blender-render)" in err
    assert "scripts/ folder" in err


def test_job_type_with_other_settings_is_not_used(write_scenes, tmp_path, capsys):
    scenes = write_scenes(["a.json"])
    old = [
        {
            "name": "ldp-bake",
            "label": "LDP Bake (old)",
            "settings": [
                {"key": "scene", "type": "string", "required": True},
                {"key": "out_dir", "type": "string", "required": True},
            ],
        }
    ]
    with FakeManager(job_types=old) as manager:
        status = main(submit(manager.url, scenes, str(tmp_path / "out")))
    err = capsys.readouterr().err
    assert status == 2 and manager.jobs == {}
    assert "does not match this submitter" in err and "'scene'" in err


def test_job_the_manager_cannot_compile(write_scenes, tmp_path, capsys):
    def refuse(settings: dict) -> list[str]:
        raise ValueError('ldp-bake: setting "scenes" must be a non-empty JSON list')

    scenes = write_scenes(["a.json"])
    with FakeManager(compile_job=refuse) as manager:
        status = main(submit(manager.url, scenes, str(tmp_path / "out")))
    err = capsys.readouterr().err
    assert status == 2 and manager.jobs == {}
    assert f"POST {manager.url}/api/v3/jobs failed with HTTP 400: ldp-bake: setting" in err


def test_unreachable_manager(write_scenes, tmp_path, capsys):
    scenes = write_scenes(["a.json"])
    with socket.socket() as probe:  # a port that nothing listens on once it is closed
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    url = f"http://127.0.0.1:{port}"
    status = main(submit(url, scenes, str(tmp_path / "out")))
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith(f"ldp: error: cannot reach the Flamenco Manager at {url}: ")
    assert "refused" in err.lower()


@pytest.mark.parametrize(
    ("version_file", "expected"),
    [
        (None, "does not look like a Flamenco Manager: GET /api/v3/version answered HTTP 404"),
        ("<html>hello</html>", "is not JSON: b'<html>hello</html>'; is this a Flamenco Manager?"),
        ('{"hello": 1}', "does not look like a Flamenco Manager"),
    ],
)
def test_not_a_flamenco_manager(write_scenes, tmp_path, capsys, version_file, expected):
    """A plain web server (serving files from a folder) in place of the Manager."""
    scenes = write_scenes(["a.json"])
    if version_file is not None:
        (tmp_path / "api" / "v3").mkdir(parents=True)
        (tmp_path / "api" / "v3" / "version").write_text(version_file)

    class Quiet(SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    server = HTTPServer(("127.0.0.1", 0), lambda *a: Quiet(*a, directory=str(tmp_path)))
    thread = Thread(target=server.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True)
    thread.start()
    try:
        url = f"http://127.0.0.1:{server.server_address[1]}"
        status = main(submit(url, scenes, str(tmp_path / "out")))
    finally:
        server.shutdown()
        server.server_close()
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("ldp: error: ") and expected in err


def test_busy_manager_is_asked_again(write_scenes, tmp_path, capsys):
    scenes = write_scenes(["a.json"])
    with FakeManager(busy_polls=2) as manager:
        status = main(submit(manager.url, scenes, str(tmp_path / "out")))
    assert status == 0, capsys.readouterr().err
    assert manager.busy_polls == 0


def test_timeout_leaves_the_job_running(write_scenes, tmp_path, capsys):
    scenes = write_scenes(["a.json", "b.json"])
    with FakeManager() as manager:
        extra = ("--timeout", "0", "--poll-interval", "0.01")
        status = main(submit(manager.url, scenes, str(tmp_path / "out"), *extra))
    err = capsys.readouterr().err
    assert status == 2
    assert "is still" in err and "keeps running on the farm" in err


def test_no_wait_prints_the_job(write_scenes, tmp_path, capsys):
    scenes = write_scenes(["a.json"])
    with FakeManager() as manager:
        status = main(submit(manager.url, scenes, str(tmp_path / "out"), "--no-wait"))
    out = capsys.readouterr().out
    (job_id,) = manager.jobs
    assert status == 0
    assert out.strip() == f"job {job_id} queued: {manager.url}/app/jobs/{job_id}"
    assert [path for _, path, _ in manager.requests][-1] == "/api/v3/jobs"


def test_bad_manager_url(write_scenes, tmp_path, capsys):
    scenes = write_scenes(["a.json"])
    assert main(submit("manager:8080", scenes, str(tmp_path / "out"))) == 2
    assert "--manager must be an http(s) URL" in capsys.readouterr().err


def test_end_to_end_with_the_job_type_compiled_by_node(node, write_scenes, tmp_path, capsys):
    """The stand-in Manager compiles the submitted job with the real ldp_bake.js."""

    def compile_with_node(settings: dict) -> list[str]:
        done = subprocess.run(
            [node, str(SANDBOX), str(JOB_SCRIPT)],
            input=json.dumps({"name": "e2e", "settings": settings}),
            capture_output=True,
            text=True,
            timeout=60,
        )
        result = json.loads(done.stdout)
        if done.returncode != 0:
            raise ValueError(result["error"])
        return [task["name"] for task in result["tasks"]]

    scenes = write_scenes(["x.json", "night/y.json"])
    with FakeManager(compile_job=compile_with_node, fail=frozenset({"bake-night/y"})) as manager:
        status = main(submit(manager.url, scenes, str(tmp_path / "out")))
    err = capsys.readouterr().err
    assert status == 2
    assert f"bake-night/y (scene {tmp_path / 'scenes' / 'night' / 'y.json'})" in err


def test_blend_frame_start_and_variables_reach_the_settings(write_scenes, tmp_path, capsys):
    scenes = write_scenes(["a.json"])
    blend = tmp_path / "set.blend"
    blend.write_bytes(b"BLENDER")
    extra = ("--blend", str(blend), "--frame-start", "0", "--priority", "70")
    extra += ("--runner", "blender-script", "--ldp-root", "{ldp_root}")
    with FakeManager() as manager:
        status = main(submit(manager.url, scenes, str(tmp_path / "o"), *extra))
    assert status == 0, capsys.readouterr().err
    body = submitted_body(manager)
    assert body["priority"] == 70
    settings = body["settings"]
    assert settings["blend"] == str(blend) and settings["frame_start"] == 0
    assert settings["ldp_root"] == "{ldp_root}" and settings["runner"] == "blender-script"


def test_negative_poll_interval_is_refused(write_scenes, tmp_path, capsys):
    scenes = write_scenes(["a.json"])
    extra = ("--poll-interval", "-1")
    assert main(submit("http://127.0.0.1:1", scenes, str(tmp_path / "o"), *extra)) == 2
    assert "--poll-interval and --timeout must be >= 0" in capsys.readouterr().err


@pytest.mark.parametrize("runner", [None, "blender-script", "python"])
def test_each_runner_sends_only_its_settings(write_scenes, ldp_root, tmp_path, capsys, runner):
    scenes = write_scenes(["a.json"])
    runner_args = () if runner is None else ("--runner", runner, "--ldp-root", str(ldp_root))
    with FakeManager() as manager:
        status = main(submit(manager.url, scenes, str(tmp_path / "o"), *runner_args))
    assert status == 0, capsys.readouterr().err
    settings = submitted_body(manager)["settings"]
    assert settings["runner"] == (runner or "blender")
    if runner is None:  # the extension's command: no checkout, no Python
        assert "ldp_root" not in settings and "python_exe" not in settings
    else:
        assert settings["ldp_root"] == str(ldp_root)
        assert ("python_exe" in settings) == (runner == "python")
    if runner == "python":
        assert settings["python_exe"] == "{ldp_python}"


def test_ldp_root_only_with_a_script_runner(write_scenes, ldp_root, tmp_path, capsys):
    scenes = write_scenes(["a.json"])
    extra = ("--ldp-root", str(ldp_root))
    assert main(submit("http://127.0.0.1:1", scenes, str(tmp_path / "o"), *extra)) == 2
    assert "--ldp-root is only for --runner blender-script or python" in capsys.readouterr().err


def test_submitter_needs_only_the_standard_library():
    """Importing the farm package with numpy blocked works: submit hosts need no numpy."""
    code = (
        "import sys; sys.modules['numpy'] = None\n"
        "import ldp_core.farm.cli, ldp_core.farm.flamenco_submit, ldp_core.farm.bake_tasks\n"
        "print(sorted(m for m in sys.modules if m.startswith('ldp_core')))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "ldp_core.scene" not in done.stdout
