"""What a run leaves behind: ``scripts/run.sh`` removes its temporary Blender user folder,
and the extension zip's ``dist/`` is ignored by git (issue 16)."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _stub(path: Path, body: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("#!/usr/bin/env bash\n" + body)
    path.chmod(path.stat().st_mode | stat.S_IXUSR)


def test_run_sh_leaves_no_temporary_folder(tmp_path):
    """run.sh in a stand-in checkout: setup, ldp and python are stubs; the stub python
    checks that Blender's user folder exists while it runs."""
    root = tmp_path / "checkout"
    (root / "scripts").mkdir(parents=True)
    shutil.copy2(REPO / "scripts" / "run.sh", root / "scripts" / "run.sh")
    _stub(root / "scripts" / "setup_env.sh", "exit 0\n")
    _stub(root / ".venv" / "bin" / "ldp", "exit 0\n")
    _stub(root / ".venv" / "bin" / "python",
          'test -d "$BLENDER_USER_RESOURCES" || exit 3\n'
          'echo "$BLENDER_USER_RESOURCES" > "$(dirname "$0")/user_dir"\n')  # fmt: skip
    temp = tmp_path / "temp"
    temp.mkdir()
    env = {**os.environ, "TMPDIR": str(temp)}
    command = ["bash", str(root / "scripts" / "run.sh")]
    done = subprocess.run(command, capture_output=True, text=True, env=env, timeout=60)
    assert done.returncode == 0, done.stderr
    assert (root / ".venv" / "bin" / "user_dir").read_text().startswith(str(temp))
    assert list(temp.iterdir()) == []


def test_dist_is_ignored_by_git():
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    done = subprocess.run(["git", "check-ignore", "-q", "dist/ldp_push.zip"], cwd=REPO)
    assert done.returncode == 0
