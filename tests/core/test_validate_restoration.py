"""scripts/studies/validate_restoration.py reproduces the restoration table of
docs/restoration.md."""

import re
from pathlib import Path

import pytest

from ._synthetic import load_script

REPO_ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.data
def test_shipped_restoration_reproduces_the_documented_table(data_dir, capsys):
    script = load_script("studies/validate_restoration")
    assert script.main(["--data", str(data_dir), "--models", str(REPO_ROOT / "models")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("20 validation trials, 63 people, 5411 person-frames (GT IPM)")
    printed = {
        line[:28].strip(): line[28:].split() for line in out.splitlines()[2:] if line.strip()
    }
    doc = (REPO_ROOT / "docs" / "restoration.md").read_text(encoding="utf-8")

    def row(label):
        found = re.search(rf"^\| {re.escape(label)} \| (.+) \|$", doc, re.M)
        assert found, label
        return [c.strip().strip("*").removesuffix(" cm") for c in found.group(1).split("|")]

    assert printed["restoration (Restorer)"] == row("same files through `Restorer` (onnxruntime)")
    assert printed["frozen pose on GT hip"] == row("frozen first pose on the recorded hip")
    # Restoration must beat the frozen pose on every part (else the networks are broken):
    # by 20 % overall and on the legs, by 15 % on the upper body, which moves least (the
    # fixed-stop set: 3.72 / 3.48 / 3.88 cm against 5.14 / 5.69 / 4.76 cm, upper 0.82x).
    restored, frozen = (list(map(float, printed[k])) for k in printed)
    bounds = (0.8, 0.8, 0.85)  # all, lower, upper
    assert all(r < b * f for r, f, b in zip(restored, frozen, bounds, strict=True))
