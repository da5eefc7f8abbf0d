"""``scripts/render_demo.py`` (the bake-and-render step of ``scripts/run.sh``) end to end in a
subprocess: the demo scene baked into a .blend and one frame rendered."""

from __future__ import annotations

import os
import subprocess
import sys

from . import USER_DIR
from .helpers import REPO


def test_the_demo_bakes_and_renders(tmp_path):
    env = dict(os.environ, BLENDER_USER_RESOURCES=USER_DIR)
    argv = [sys.executable, str(REPO / "scripts" / "render_demo.py"),
            "--scene", str(REPO / "examples" / "demo_line5.json"), "--out", str(tmp_path),
            "--frames", "40", "--samples", "1"]  # fmt: skip
    done = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert (tmp_path / "demo.blend").stat().st_size > 0
    assert [p.name for p in tmp_path.glob("demo_*.png")] == ["demo_0041.png"]
