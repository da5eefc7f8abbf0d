"""Paths the farm tests share (a plain module: test files must not import ``conftest``,
which is a different module in every test folder)."""

from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO_ROOT = HERE.parents[1]
JOB_SCRIPT = REPO_ROOT / "farm" / "flamenco" / "ldp_bake.js"
SANDBOX = HERE / "flamenco_sandbox.js"
