"""scripts/ is a house of rooms that say what they are (issue 16): every file has its line in
its folder's README, every README line names a file that is there, and no script reaches
another one through ``sys.path`` (the package, or one module of its own room, only)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"
ROOMS = ("studies", "reports", "bench")
LINE = re.compile(r"^- `([\w.]+)`:", re.M)

#: Blender-side scripts find the add-on (the installed extension or this checkout's copy)
#: through the one loader of a checkout, ``scripts/bake_blend.py``'s ``load_addon``, and the
#: stand-in rigs of other conventions in tests/blender/rigs.py.
LOADED_BY_PATH = {"bake_blend.py", "rigs.py"}


def _folders() -> list[Path]:
    return [SCRIPTS, *(SCRIPTS / room for room in ROOMS)]


def test_the_rooms_are_the_only_folders():
    folders = {p.name for p in SCRIPTS.iterdir() if p.is_dir() and p.name != "__pycache__"}
    assert folders == set(ROOMS)


@pytest.mark.parametrize("folder", _folders(), ids=lambda p: p.name)
def test_every_file_has_its_readme_line_and_every_line_its_file(folder):
    named = LINE.findall((folder / "README.md").read_text(encoding="utf-8"))
    files = sorted(p.name for p in folder.iterdir() if p.suffix in (".py", ".sh"))
    assert sorted(named) == files
    assert len(named) == len(set(named))


def test_the_check_reads_a_readme_line_per_file():
    assert LINE.findall("intro\n- `a.py`: does a.\n- `b.sh`: does b; `c.py` is mentioned\n") == [
        "a.py",
        "b.sh",
    ]


@pytest.mark.parametrize(
    "path", sorted(SCRIPTS.rglob("*.py")), ids=lambda p: p.relative_to(SCRIPTS).as_posix()
)
def test_scripts_import_only_the_package_or_their_own_room(path):
    text = path.read_text(encoding="utf-8")
    assert "sys.path" not in text, "a script reaches others through sys.path"
    siblings = {p.stem for p in path.parent.glob("*.py")} - {path.stem}
    others = {p.stem for p in SCRIPTS.rglob("*.py")} - siblings - {path.stem}
    for target in set(re.findall(r"""["'/](\w+)\.py["']""", text)) & (others | siblings):
        loaded = re.search(rf"(?:spec_from_file_location|module_from_path)\([^)]*{target}",
                           text, re.S)  # fmt: skip
        assert not loaded or f"{target}.py" in LOADED_BY_PATH, f"loads {target}.py by path"
    imported = set(re.findall(r"^(?:from|import) (\w+)", text, re.M))
    assert not imported & others, f"imports a script of another room: {imported & others}"
    assert len(imported & siblings) <= 1, "more than one module of its own room"


def test_a_script_s_user_error_is_one_line_and_status_2(capsys):
    from ldp_core.errors import DataError, one_line_errors

    @one_line_errors("study")
    def main(argv=None):
        if argv:
            raise DataError("no such folder")
        return 0

    assert main() == 0 and main(["x"]) == 2
    assert capsys.readouterr().err == "study: error: no such folder\n"

    @one_line_errors("study")
    def buggy():
        raise ValueError("a bug keeps its traceback")

    with pytest.raises(ValueError):
        buggy()
