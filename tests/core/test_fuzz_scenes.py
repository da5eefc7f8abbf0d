"""A few hundred mutated scenes (``scripts/studies/fuzz_scenes.py``, seeded): each is refused
at load with one ``scene: `` line or predicted with finite, bounded motion; some also run through
``ldp predict``, which exits 0 with a complete folder or 2 with one line and no leftovers.
The full set: ``.venv/bin/python scripts/studies/fuzz_scenes.py`` (2200 cases)."""

from __future__ import annotations

import pytest

from ._synthetic import load_script


@pytest.fixture(scope="module")
def fuzz():
    return load_script("studies/fuzz_scenes")


#: A numpy warning (overflow, invalid value) is how a blow-up starts: an error here, so that it
#: counts as the crash or late failure it announces (issue 16: "numpy warnings first").
@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("seed", [101, 202])
def test_mutated_scenes_are_refused_or_bounded(fuzz, seed):
    result = fuzz.fuzz(120, seed, cli_every=20, timeout_s=60.0, log=None)
    counts = result["counts"]
    assert result["failures"] == [], result["failures"][:5]
    assert counts["refused"] + counts["predicted"] == 120
    assert counts["predicted"] >= 15 and counts["refused"] >= 50, counts  # both kinds covered


def test_the_cases_are_reproducible(fuzz, tmp_path):
    bvh = fuzz.bvh_fixtures(tmp_path)
    first = fuzz.mutated_scenes(40, 7, bvh)
    again = fuzz.mutated_scenes(40, 7, bvh)
    assert [c.text for c in first] == [c.text for c in again]
    assert len({c.text for c in first}) > 30
