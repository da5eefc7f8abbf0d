"""The docs say true things about files and commands.

* Every repository path named in a fenced code block of README.md, docs/*.md and the
  folders' README.md exists (``examples/….json``, ``scripts/….py`` …), and every scene
  given to ``ldp predict`` in a bash block exists or is written earlier in that block.
* Bash blocks run the project's tools from ``.venv/bin/``: no bare ``python``, ``pip``,
  ``ldp``, ``pytest`` or ``ruff`` command.
* The scene examples (JSON blocks with ``"version"``) of README.md and docs/SCENES.md
  load as they are, BVH paths resolved against ``examples/``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from ldp_core.scene import load_scene

from ._synthetic import load_script

REPO = Path(__file__).resolve().parents[2]
DOCS = sorted(
    {REPO / "README.md", *(REPO / "docs").glob("*.md"), *REPO.glob("*/README.md")}
    - {REPO / ".venv" / "README.md"}
)

#: Docs owned by others with a known stale line (asked for in notes/requests.md);
#: strict: once fixed, the entry must go.
NOT_YET: dict[str, str] = {}

PATH = re.compile(
    r"(?<![\w./-])((?:examples|scripts|ldp_core|docs|tests|farm|blender_addon|models)/"
    r"[\w./-]*\.(?:json|py|sh|bvh|md|js|onnx|npz|toml))"
)
#: Where a command line chains another command: ``&&``, ``||``, ``;`` or a pipe, but not the
#: ``|`` between alternatives inside ``[...]`` (``[--runner blender-script|python]``).
CHAIN = re.compile(r"&&|\|\||;|\|(?![^\[]*\])")
BARE = re.compile(r"^(?:[A-Z_][A-Z0-9_]*=\S+\s+)*(python3?|pip3?|ldp|pytest|ruff)(?:\s|$)")


def blocks(path: Path) -> list[tuple[str, int, list[str]]]:
    """Fenced code blocks of a Markdown file: (language, first line number, lines)."""
    out, lang, start, body = [], None, 0, []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        fence = line.strip()
        if fence.startswith("```"):
            if lang is None:
                lang, start, body = fence[3:].strip() or "text", number + 1, []
            else:
                out.append((lang, start, body))
                lang = None
        elif lang is not None:
            body.append(line)
    return out


def commands(lines: list[str]) -> list[tuple[int, str]]:
    """(offset, command) of each command in a bash block: comments dropped, continued
    lines joined, ``&&`` / ``;`` / ``|`` chains split."""
    out, pending, first = [], "", 0
    for k, line in enumerate(lines):
        text = line.split(" #", 1)[0].rstrip() if not line.lstrip().startswith("#") else ""
        if not pending:
            first = k
        if text.endswith("\\"):
            pending += text[:-1] + " "
            continue
        whole, pending = (pending + text).strip(), ""
        for part in CHAIN.split(whole):
            if part.strip():
                out.append((first, part.strip()))
    return out


def _doc_id(path: Path) -> str:
    return str(path.relative_to(REPO))


def _params(known: dict):
    for path in DOCS:
        marks = ()
        if path.name in known:
            marks = pytest.mark.xfail(strict=True, reason=f"not ours yet: {known[path.name]}")
        yield pytest.param(path, marks=marks, id=_doc_id(path))


def test_the_checks_find_what_they_look_for(tmp_path):
    doc = tmp_path / "x.md"
    doc.write_text(
        "text `python a.py` inline is not a block\n"
        "```bash\n"
        "# a comment: python is fine here\n"
        "OMP_NUM_THREADS=1 python scripts/x.py --a \\\n"
        "    --b   # continued\n"
        "cd x && ldp predict crowd.json --out o\n"
        "a [--runner b|c] | pip list\n"
        ".venv/bin/ldp predict examples/line5.json --out o\n"
        "```\n"
    )
    (lang, start, lines), = blocks(doc)  # fmt: skip
    assert (lang, start) == ("bash", 3)
    found = [(k, c) for k, c in commands(lines)]
    assert found == [
        (1, "OMP_NUM_THREADS=1 python scripts/x.py --a      --b"),
        (3, "cd x"),
        (3, "ldp predict crowd.json --out o"),
        (4, "a [--runner b|c]"),
        (4, "pip list"),
        (5, ".venv/bin/ldp predict examples/line5.json --out o"),
    ]
    assert [BARE.match(c).group(1) for _, c in found if BARE.match(c)] == ["python", "ldp", "pip"]
    assert PATH.findall("see examples/line5.json, scripts/run.sh.") == [
        "examples/line5.json",
        "scripts/run.sh",
    ]


@pytest.mark.parametrize("path", list(_params(NOT_YET)))
def test_commands_in_bash_blocks_come_from_the_venv(path):
    bare = [
        f"{_doc_id(path)}:{start + k}: {command}"
        for lang, start, lines in blocks(path)
        if lang in ("bash", "sh", "shell")
        for k, command in commands(lines)
        if BARE.match(command)
    ]
    assert bare == []


@pytest.mark.parametrize("path", list(_params({})))
def test_paths_in_code_blocks_exist(path):
    missing = []
    for lang, start, lines in blocks(path):
        for k, line in enumerate(lines):
            missing += [
                f"{_doc_id(path)}:{start + k}: {p}"
                for p in PATH.findall(line)
                if not (REPO / p.rstrip(".")).exists()
            ]
        if lang not in ("bash", "sh", "shell"):
            continue
        written: set[str] = set()
        for k, command in commands(lines):
            words = command.split()
            for flag in ("--write-scene", "--out"):
                if flag in words[:-1]:
                    written.add(words[words.index(flag) + 1])
            if "predict" in words and words[0].endswith("ldp"):
                scene = words[words.index("predict") + 1]
                placeholder = scene.isupper() or scene.split(".")[0].isupper()
                if not placeholder and scene not in written and not (REPO / scene).exists():
                    missing.append(f"{_doc_id(path)}:{start + k}: scene {scene}")
    assert missing == []


@pytest.mark.parametrize("path", list(_params({})))
def test_a_bash_block_predicts_into_an_out_once_or_with_overwrite(path):
    """Pasted as it stands, a block must run: a second ``ldp predict --out X`` into the same
    X is refused ("exists and is not empty") unless it says ``--overwrite``."""
    again = []
    for lang, start, lines in blocks(path):
        if lang not in ("bash", "sh", "shell"):
            continue
        written: dict[str, int] = {}
        for k, command in commands(lines):
            words = command.split()
            if not (words and words[0].endswith("ldp") and "predict" in words):
                continue
            if "--out" in words[:-1]:
                out = words[words.index("--out") + 1]
                if out in written and "--overwrite" not in words:
                    again.append(f"{_doc_id(path)}:{start + k}: --out {out} (line {written[out]})")
                written.setdefault(out, start + k)
    assert again == []


@pytest.mark.parametrize("doc", ["README.md", "docs/SCENES.md"])
def test_scene_examples_in_the_docs_load(doc):
    examples = [
        json.loads("\n".join(lines))
        for lang, _, lines in blocks(REPO / doc)
        if lang == "json" and '"version"' in "\n".join(lines)
    ]
    assert examples, f"{doc}: no scene example found"
    for data in examples:
        scene = load_scene(data, base_dir=REPO / "examples")
        assert len(scene.people) == len(data["people"])


def test_the_crowd_scene_of_scaling_md_can_be_written(tmp_path):
    out = tmp_path / "crowd.json"
    assert load_script("bench/bench").main(["--people", "60", "--frames", "30", "--write-scene",
                                       str(out)]) == 0  # fmt: skip
    scene = load_scene(out)
    assert len(scene.people) == 60 and scene.frames == 30 and scene.pushes


def _extras(script: str) -> str:
    text = (REPO / "scripts" / script).read_text(encoding="utf-8")
    return re.search(r"setup_env\.sh\"? ([\w,]+)", text).group(1)


def test_readme_says_which_extras_the_scripts_install():
    readme = " ".join((REPO / "README.md").read_text(encoding="utf-8").split())
    for script in ("run.sh", "test.sh"):
        assert f"`scripts/{script}` asks for `{_extras(script)}`" in readme, script
    assert f"`scripts/run.sh` installs the extras `{_extras('run.sh')}`" in readme


def test_readme_lists_the_packages_of_each_extra():
    import tomllib

    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    for name, requirements in extras.items():
        row = next(line for line in readme.splitlines() if line.startswith(f"| extra `{name}` |"))
        listed = row.split("|")[2]
        for requirement in requirements:
            package = re.match(r"[\w-]+", requirement).group(0)
            assert f"`{package}" in listed, f"README: extra {name} does not list {package}"
