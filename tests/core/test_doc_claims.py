"""Claims of the docs that issue 16 found wrong, held in place by a doc check each:

* docs/FARM.md: the Flamenco job type's etag is the SHA-1 of its ``JOB_TYPE`` object only
  (editing ``compileJob()`` alone keeps it; the old text said every change to the script
  changes it), and a rerun of a bake gives the same motion, not the same file bytes (zstd;
  the old text said a rerun "rewrites the same file");
* README.md: the test section names a bullet for each of the five tiers, i.e. each folder of
  ``tests/``, and the layout line counts them.
"""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _flat(path: Path) -> str:
    return " ".join(path.read_text(encoding="utf-8").split())


def test_farm_md_says_what_the_etag_hashes():
    farm = _flat(REPO / "docs" / "FARM.md")
    assert "The job type's `etag` is the SHA-1 of the job type" in farm
    assert "script's `JOB_TYPE` object" in farm
    assert "`compileJob()` is not part of it" in farm
    assert "Editing only `compileJob()` (or the helpers it calls) keeps the etag" in farm
    assert not re.search(r"every change to the script changes", farm, re.I)


def test_farm_md_says_a_rerun_gives_the_same_motion_not_the_same_bytes():
    farm = _flat(REPO / "docs" / "FARM.md")
    assert "a rerun writes the same motion" in farm
    assert "It does not write the same file bytes" in farm and "zstd" in farm
    assert "compare reruns by their motion, not by a checksum of the file" in farm
    assert not re.search(r"rerun (re)?writes the same file", farm)
    # the test it names exists
    test = "test_a_rerun_bakes_the_same_motion_into_other_bytes"
    assert test in farm
    assert f"def {test}(" in (REPO / "tests/blender/test_bake_blend.py").read_text("utf-8")


def _tiers() -> list[str]:
    return sorted(
        p.name for p in (REPO / "tests").iterdir() if p.is_dir() and p.name != "__pycache__"
    )


def test_readme_names_every_test_tier():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    section = readme.split("\n## Tests\n", 1)[1].split("\n## ", 1)[0]
    bullets = sorted(re.findall(r"^\* `tests/(\w+)/`:", section, re.M))
    assert bullets == _tiers()
    words = {4: "four", 5: "five", 6: "six"}
    count = words.get(len(_tiers()), str(len(_tiers())))
    layout = next(line for line in readme.splitlines() if line.startswith("tests/ "))
    assert f"in {count} tiers" in layout and all(f"{t}/" in layout for t in _tiers()), layout
    tests_readme = (REPO / "tests" / "README.md").read_text(encoding="utf-8")
    assert f"in {count} tiers" in tests_readme
