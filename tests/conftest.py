"""Shared pytest fixtures.

``data_dir`` resolves the FZJ Push data folder (env ``LDP_DATA``, else
``../shared/data/fzj_push`` next to the repository) and skips the test when it is
absent, so the numpy-only tiers run anywhere. Tests using it carry ``@pytest.mark.data``.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def _find_data_dir() -> Path | None:
    candidates = []
    if os.environ.get("LDP_DATA"):
        candidates.append(Path(os.environ["LDP_DATA"]))
    candidates.append(REPO_ROOT.parent / "shared" / "data" / "fzj_push")
    for candidate in candidates:
        if (candidate / "split.json").is_file():
            return candidate.resolve()
    return None


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """The FZJ Push data folder; skips the test when it cannot be found."""
    found = _find_data_dir()
    if found is None:
        pytest.skip("FZJ Push data not found: set LDP_DATA or put it at ../shared/data/fzj_push")
    return found
