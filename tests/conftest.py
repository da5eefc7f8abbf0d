"""Shared pytest fixtures.

``data_dir`` resolves the FZJ Push data folder (env ``LDP_DATA`` alone when set, else
``../shared/data/fzj_push`` next to the repository, as ``ldp_core.data.resolve_data_dir``
does) and skips the test when it is absent, so the numpy-only tiers run anywhere.
Tests using it carry ``@pytest.mark.data``.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def _find_data_dir() -> Path | None:
    if os.environ.get("LDP_DATA"):
        candidate = Path(os.environ["LDP_DATA"])
    else:
        candidate = REPO_ROOT.parent / "shared" / "data" / "fzj_push"
    return candidate.resolve() if (candidate / "split.json").is_file() else None


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """The FZJ Push data folder; skips the test when it cannot be found."""
    found = _find_data_dir()
    if found is None:
        pytest.skip("FZJ Push data not found: set LDP_DATA or put it at ../shared/data/fzj_push")
    return found
