"""ldp_core/provenance.py: the one git-state helper (commit, uncommitted changes), the paths
and command lines that reports print."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from ldp_core import provenance
from ldp_core.provenance import (
    NOT_A_CHECKOUT,
    display_path,
    git_commit,
    git_state,
    script_command,
)

REPO = Path(__file__).resolve().parents[2]

needs_git = pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")


def _git(repo: Path, *args: str) -> str:
    done = subprocess.run(
        ["git", "-c", "user.name=t", "-c", "user.email=t@t", *args],
        cwd=repo, capture_output=True, text=True, check=True,
    )  # fmt: skip
    return done.stdout.strip()


@pytest.fixture
def repo(tmp_path):
    _git(tmp_path, "init", "-q")
    (tmp_path / "code").mkdir()
    (tmp_path / "code" / "a.py").write_text("a = 1\n")
    (tmp_path / "notes.txt").write_text("n\n")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "commit", "-q", "-m", "one")
    return tmp_path


@needs_git
def test_commit_and_uncommitted_changes(repo):
    head = _git(repo, "rev-parse", "HEAD")
    assert git_commit(repo) == head and re.fullmatch(r"[0-9a-f]{40}", head)
    assert head.startswith(git_commit(repo, short=True)) and len(git_commit(repo, True)) < 40
    assert git_state(repo) == head
    (repo / "untracked.txt").write_text("new\n")  # untracked files do not count
    assert git_state(repo) == head
    (repo / "notes.txt").write_text("changed\n")
    assert git_state(repo) == f"{head} (with uncommitted changes)"
    # only some paths: a change elsewhere is not a change of the code
    assert git_state(repo, paths=("code",)) == head
    (repo / "code" / "a.py").write_text("a = 2\n")
    short = git_commit(repo, short=True)
    assert git_state(repo, short=True, paths=("code", "models/")) == (
        f"{short} (with uncommitted changes in code/, models/)"
    )


def test_outside_a_checkout_it_says_so(tmp_path):
    assert git_commit(tmp_path) == "unknown"
    assert git_state(tmp_path) == NOT_A_CHECKOUT
    assert git_state(tmp_path / "missing") == NOT_A_CHECKOUT


def test_the_default_is_this_package_s_checkout_only(monkeypatch, tmp_path):
    if (REPO / ".git").exists() and shutil.which("git"):
        assert git_commit() == _git(REPO, "rev-parse", "HEAD")
    # a package folder inside some other repository is not that repository's code
    _git(tmp_path, "init", "-q")
    inner = tmp_path / "site-packages"
    (inner / "ldp_core").mkdir(parents=True)
    monkeypatch.setattr(provenance, "PACKAGE_REPO", inner)
    assert git_commit() == "unknown" and git_state() == NOT_A_CHECKOUT


def test_no_other_copy_of_the_git_helper():
    """Scripts and the package ask git only through ldp_core/provenance.py."""
    calls = re.compile(r"""\[\s*["']git["']\s*,""")
    where = [*REPO.glob("scripts/**/*.py"), *REPO.glob("ldp_core/**/*.py")]
    copies = [
        str(p.relative_to(REPO))
        for p in where
        if p.name != "provenance.py" and calls.search(p.read_text(encoding="utf-8"))
    ]
    assert copies == []


def test_display_path_hides_the_machine_prefix():
    assert display_path(REPO.parent / "shared" / "data") == "../shared/data"
    assert display_path(REPO / "models") == "models"
    outside = Path("/") / "opt" / "fzj"
    if outside.resolve().is_relative_to(REPO.parent):
        pytest.skip("the repository lies at the file system root")
    assert display_path(outside) == str(outside.resolve())


def test_script_command_names_the_room_and_quotes_the_arguments():
    script = REPO / "scripts" / "reports" / "make_results.py"
    assert script_command(script, ["--out", "a b.md"]) == (
        ".venv/bin/python scripts/reports/make_results.py --out 'a b.md'"
    )


def test_machine_names_the_cpu_and_the_versions_in_one_line():
    info = provenance.machine()
    assert set(info) == {"cpu", "cores", "python", "numpy", "onnxruntime", "system"}
    assert info["cpu"] and info["cores"] >= 1
    line = provenance.machine_line({**info, "cpu": "X CPU", "cores": 2, "system": "S"})
    assert line.startswith("X CPU, 2 cores; Python ") and line.endswith("; S")
    assert f"numpy {info['numpy']}, onnxruntime {info['onnxruntime']}" in line
