"""Where a result came from: the git state of the checkout (the one helper for it).

``git_commit()``: the commit, or ``'unknown'``. ``git_state()``: the commit, with a note
when tracked files (optionally only some paths) differ from it — what reports and
benchmarks print next to their numbers. Both default to the repository holding this
package and answer ``unknown`` when it is not a git checkout (an installed package) or
git is missing; they never raise.
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Sequence
from pathlib import Path

#: The checkout holding this package (when it is one).
PACKAGE_REPO = Path(__file__).resolve().parents[1]
UNKNOWN = "unknown"
NOT_A_CHECKOUT = "unknown (not a git checkout)"


def _git(repo: Path, *args: str) -> str | None:
    """stdout of ``git <args>`` in ``repo`` (stripped), or None when git fails."""
    try:
        out = subprocess.run(
            ["git", *args], cwd=repo, capture_output=True, text=True, timeout=10, check=False
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def _repo(repo: str | os.PathLike | None) -> Path | None:
    """The folder to ask git in; None when the default (this package's folder) is not the
    top of a checkout (e.g. a package installed inside some other repository)."""
    if repo is not None:
        return Path(repo)
    top = _git(PACKAGE_REPO, "rev-parse", "--show-toplevel")
    if top is None or Path(top).resolve() != PACKAGE_REPO:
        return None
    return PACKAGE_REPO


def git_commit(repo: str | os.PathLike | None = None, short: bool = False) -> str:
    """``HEAD`` of ``repo`` (default: the checkout holding this package): 40 hex digits
    (``short``: git's abbreviation), or ``'unknown'``."""
    where = _repo(repo)
    if where is None:
        return UNKNOWN
    commit = _git(where, "rev-parse", *(["--short"] if short else []), "HEAD")
    return commit or UNKNOWN


def git_state(
    repo: str | os.PathLike | None = None, short: bool = False, paths: Sequence[str] = ()
) -> str:
    """``<commit>``, or ``<commit> (with uncommitted changes)`` when tracked files differ
    from it (only those under ``paths``, relative to the repository, when given: then the
    note names them); ``'unknown (not a git checkout)'`` outside a checkout."""
    commit = git_commit(repo, short)
    if commit == UNKNOWN:
        return NOT_A_CHECKOUT
    where = _repo(repo)
    dirty = _git(where, "status", "--porcelain", "--untracked-files=no", "--", *paths)
    if not dirty:  # clean, or git status failed: nothing to add
        return commit
    where_note = " in " + ", ".join(f"{p.rstrip('/')}/" for p in paths) if paths else ""
    return f"{commit} (with uncommitted changes{where_note})"
