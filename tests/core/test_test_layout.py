"""The test suite itself: its folders do not shadow packages or each other's helpers, and
only real warnings are shown (issue 16, "Tests and CI that say what they check")."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def pytest_run(*args: str, cwd: Path = REPO, env=None) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args]
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=300, env=env)


def test_farm_and_ray_tiers_collect_together():
    done = pytest_run("--co", "tests/farm", "tests/ray")
    assert done.returncode == 0, done.stdout[-2000:]


#: A ``sitecustomize`` that makes Ray look uninstalled (``find_spec`` finds nothing, ``import``
#: fails), so the check runs where the ``ray`` extra is installed, as in CI.
HIDE_RAY = """
import importlib.abc, importlib.util, sys
_find_spec = importlib.util.find_spec
def _hidden(name):
    return name == "ray" or name.startswith("ray.")
def find_spec(name, package=None):
    return None if _hidden(name) else _find_spec(name, package)
importlib.util.find_spec = find_spec
class _NoRay(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if _hidden(name):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, _NoRay())
"""


def test_without_ray_the_ray_tier_skips_instead_of_erroring(tmp_path):
    """The whole tier, with Ray hidden: every test that needs Ray skips, none fails."""
    (tmp_path / "sitecustomize.py").write_text(HIDE_RAY)
    path = [str(tmp_path), *filter(None, [os.environ.get("PYTHONPATH")])]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(path), "OMP_NUM_THREADS": "1"}
    hidden = subprocess.run([sys.executable, "-c", "import importlib.util as u, sys; "
                             "sys.exit(u.find_spec('ray') is not None)"], env=env)  # fmt: skip
    assert hidden.returncode == 0, "the stand-in did not hide ray"
    done = pytest_run("tests/ray", "-rs", env=env)
    assert done.returncode == 0, done.stdout[-3000:]
    assert "skipped" in done.stdout and "ray is not installed" in done.stdout, done.stdout[-2000:]


def test_pyparsing_deprecations_are_filtered_and_real_warnings_show(tmp_path):
    pytest.importorskip("matplotlib")
    (tmp_path / "test_w.py").write_text(
        "import warnings\n"
        "def test_w():\n"
        "    import matplotlib\n    matplotlib.use('Agg')\n    import matplotlib.pyplot\n"
        "    matplotlib.pyplot.figure()\n"
        "    warnings.warn('a real one', UserWarning)\n"
    )
    done = pytest_run("-c", str(REPO / "pyproject.toml"), "--rootdir", str(tmp_path),
                      str(tmp_path / "test_w.py"), cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stdout[-2000:]
    assert "a real one" in done.stdout and "1 passed, 1 warning in" in done.stdout, done.stdout[
        -2000:
    ]
    assert "deprecated - use" not in done.stdout
