"""Fixtures of the farm tests: scene files, a stand-in checkout and Blender, Node.

``BAKE_STAND_IN`` parses the real bake's arguments and writes ``--out`` atomically
(temporary file, then rename); it fails (exit status 1) for scenes whose file name starts
with ``broken``. ``ldp_root`` is a checkout with it as ``scripts/bake_blend.py``.
``fake_blender`` is an executable with the extension "installed": it accepts exactly
``-b --command ldp_bake ARGS`` (runs the stand-in bake with ARGS, as the extension's command)
or ``-b --python-exit-code 1 -P SCRIPT -- ARGS`` (runs SCRIPT with ARGS, as Blender does);
it appends its arguments to ``blender_calls.jsonl``.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from farm_paths import JOB_SCRIPT, SANDBOX

BAKE_STAND_IN = """\
import argparse, json, os, sys
parser = argparse.ArgumentParser()
parser.add_argument("--scene", required=True)
parser.add_argument("--out", required=True)
parser.add_argument("--blend")
parser.add_argument("--frame-start", type=int)
args = parser.parse_args()
if os.path.basename(args.scene).startswith("broken"):
    sys.exit(f"cannot bake {args.scene}")
tmp = args.out + ".tmp"
with open(tmp, "w") as handle:
    json.dump({"scene": args.scene, "blend": args.blend, "frame_start": args.frame_start}, handle)
os.replace(tmp, args.out)
"""

BLENDER_STAND_IN = """\
#!{python}
import json, os, runpy, sys
args = sys.argv[1:]
with open(os.path.join({log_dir!r}, "blender_calls.jsonl"), "a") as log:
    log.write(json.dumps(args) + "\\n")
if args[:3] == ["-b", "--command", "ldp_bake"]:
    script, sys.argv = {extension!r}, [{extension!r}] + args[3:]
elif args[:4] == ["-b", "--python-exit-code", "1", "-P"] and args[5] == "--":
    script, sys.argv = args[4], [args[4]] + args[6:]
else:
    sys.exit(f"unexpected blender arguments: {{args}}")
try:
    runpy.run_path(script, run_name="__main__")
except SystemExit as exc:
    sys.exit(1 if exc.code not in (0, None) else 0)
"""


def scene_dict(push_frame: int = 5) -> dict:
    """A minimal valid scene (JSON v1): one default person, one medium push."""
    return {
        "version": 1,
        "fps": 60,
        "frames": 30,
        "seed": 0,
        "friction": None,
        "people": [{"name": "p", "mass_kg": 75, "pose": "default", "heading_deg": 0.0}],
        "pushes": [
            {
                "person": "p",
                "start_frame": push_frame,
                "duration_frames": 10,
                "preset": "medium",
                "direction_deg": 0,
                "height_m": 1.3,
            }
        ],
    }


@pytest.fixture(autouse=True)
def _no_proxy(monkeypatch):
    """Loopback requests must not go through a proxy from the environment."""
    for name in ("http_proxy", "https_proxy", "HTTP_PROXY", "HTTPS_PROXY", "all_proxy"):
        monkeypatch.delenv(name, raising=False)


@pytest.fixture
def write_scenes(tmp_path):
    """``write_scenes(["a.json", "crowd/b.json"])`` -> their absolute paths under tmp."""

    def write(names: list[str], folder: str = "scenes") -> list[str]:
        paths = []
        for i, name in enumerate(names):
            path = tmp_path / folder / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(scene_dict(push_frame=5 + i)))
            paths.append(str(path))
        return paths

    return write


@pytest.fixture
def ldp_root(tmp_path) -> Path:
    root = tmp_path / "ldp root"
    (root / "scripts").mkdir(parents=True)
    (root / "scripts" / "bake_blend.py").write_text(BAKE_STAND_IN)
    return root


@pytest.fixture
def fake_blender(tmp_path) -> Path:
    path = tmp_path / "bin" / "blender"
    path.parent.mkdir()
    extension = tmp_path / "bin" / "ldp_bake_command.py"  # the installed extension's command
    extension.write_text(BAKE_STAND_IN)
    code = BLENDER_STAND_IN.format(
        python=sys.executable, log_dir=str(tmp_path), extension=str(extension)
    )
    path.write_text(code)
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


@pytest.fixture(scope="session")
def node() -> str:
    found = shutil.which("node")
    if found is None:
        pytest.skip("node (Node.js 20) is not installed: the Flamenco job type tests need it")
    return found


@pytest.fixture
def compile_job(node):
    """``compile_job(settings)`` runs ldp_bake.js in the Flamenco stand-in under Node.

    Returns ``{"job_type", "tasks", "frame_chunker_calls", ...}``; with ``expect_error``
    it returns the error text that compileJob threw instead.
    """

    def run(settings: dict | None, expect_error: bool = False):
        request = {} if settings is None else {"name": "test", "settings": settings}
        done = subprocess.run(
            [node, str(SANDBOX), str(JOB_SCRIPT)],
            input=json.dumps(request),
            capture_output=True,
            text=True,
            timeout=60,
            env={**os.environ, "NODE_OPTIONS": ""},
        )
        if expect_error:
            assert done.returncode == 3, (done.returncode, done.stdout, done.stderr)
            return json.loads(done.stdout)["error"]
        assert done.returncode == 0, (done.stdout, done.stderr)
        return json.loads(done.stdout)

    return run
