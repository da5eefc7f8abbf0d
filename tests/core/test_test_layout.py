"""The test suite itself: its folders do not shadow packages or each other's helpers, and
only real warnings are shown (issue 16, "Tests and CI that say what they check")."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def pytest_run(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args],
                          cwd=cwd, capture_output=True, text=True, timeout=300)  # fmt: skip


def test_farm_and_ray_tiers_collect_together():
    done = pytest_run("--co", "tests/farm", "tests/ray")
    assert done.returncode == 0, done.stdout[-2000:]


@pytest.mark.skipif(importlib.util.find_spec("ray") is not None, reason="ray is installed")
def test_without_ray_the_ray_tier_skips_instead_of_erroring():
    done = pytest_run("tests/ray", "-k", "ray_engine_equals", "-rs")
    assert done.returncode == 0 and "skipped" in done.stdout, done.stdout[-2000:]
    assert "error" not in done.stdout.lower().replace("errors instead", "")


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
