"""Every command under scripts/ and its rooms answers ``--help`` with a description of whole
sentences (not a docstring's first line cut mid-sentence), and every option says what it does
and its default (argparse's ``ArgumentDefaultsHelpFormatter`` or an explicit "default").

Each Python script is run up to its argument parsing, all in one child process (the
parser is captured where it would parse ``--help``; nothing else of the script runs), so
the check is quick whatever the scripts import. Shell scripts print their header comment.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCRIPTS = REPO / "scripts"

#: Optional packages: a script that needs a missing one is skipped, not failed.
OPTIONAL = {"bpy", "torch", "ray", "matplotlib", "onnxruntime"}

HARNESS = r"""
import argparse, contextlib, io, json, os, runpy, sys

class Parsed(Exception):
    pass

found = []

def capture(self, args=None, namespace=None):
    found.append(self)
    raise Parsed

argparse.ArgumentParser.parse_known_args = capture

def parsers(roots):
    for p in roots:
        yield p
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                yield from parsers(a.choices.values())

def problems(p, top=False):
    out = []
    text = " ".join((p.description or "").split())
    if top and not text.endswith((".", "?", "!", ")")):  # a sentence, not a cut first line
        out.append(f"{p.prog}: description {text[-40:]!r} is not a whole sentence")
    shows_defaults = issubclass(p.formatter_class, argparse.ArgumentDefaultsHelpFormatter)
    for a in p._actions:
        if isinstance(a, argparse._HelpAction) or a.help == argparse.SUPPRESS:
            continue
        name = "/".join(a.option_strings) or a.dest
        if isinstance(a, argparse._SubParsersAction):  # each subcommand needs its line
            out += [f"{p.prog} {c.dest}: no help" for c in a._choices_actions if not c.help]
            continue
        if not a.help:
            out.append(f"{p.prog} {name}: no help")
        elif (a.default not in (None, False, argparse.SUPPRESS) and not shows_defaults
              and "default" not in a.help and not isinstance(a, argparse._VersionAction)):
            out.append(f"{p.prog} {name}: default {a.default!r} not shown")
    p.format_help()  # raises on a bad %-format in a help text
    return out

report = {}
for path in sys.argv[1:]:
    found.clear()
    sys.argv = [path, "--help"]
    sys.path.insert(0, os.path.dirname(path))
    entry = {"parsers": 0, "problems": [], "error": None, "missing": None}
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            runpy.run_path(path, run_name="__main__")
    except Parsed:
        pass
    except ModuleNotFoundError as exc:
        entry["missing"] = (exc.name or "").split(".")[0]
    except BaseException as exc:
        entry["error"] = f"{type(exc).__name__}: {exc}"
    try:
        for p in parsers(found[:1]):
            entry["parsers"] += 1
            entry["problems"] += problems(p, top=entry["parsers"] == 1)
    except Exception as exc:
        entry["error"] = f"help text: {type(exc).__name__}: {exc}"
    report[path] = entry
sys.stdout.write(json.dumps(report))
"""


def _commands() -> list[Path]:
    """Python scripts that are commands (have a ``__main__`` block), in scripts/ and its rooms."""
    return sorted(p for p in SCRIPTS.rglob("*.py") if "__main__" in p.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def report():
    done = subprocess.run(
        [sys.executable, "-c", HARNESS, *map(str, _commands())],
        capture_output=True, text=True, timeout=600, cwd=REPO,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout)


@pytest.mark.parametrize("name", [p.relative_to(SCRIPTS).as_posix() for p in _commands()])
def test_every_option_has_help_and_shows_its_default(report, name):
    entry = report[str(SCRIPTS / name)]
    if entry["missing"] in OPTIONAL:
        pytest.skip(f"needs {entry['missing']}")
    assert entry["error"] is None and entry["missing"] is None, entry
    assert entry["parsers"] >= 1, f"{name} has no argparse parser (so no --help)"
    assert entry["problems"] == []


def test_the_check_catches_an_option_without_help(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text(
        "import argparse\n"
        "if __name__ == '__main__':\n"
        "    p = argparse.ArgumentParser(description='Does a thing to\\n')\n"
        "    p.add_argument('--fine', default=3, help='n (default: %(default)s)')\n"
        "    p.add_argument('--quiet-default', default=3, help='n')\n"
        "    p.add_argument('--bare')\n"
        "    p.parse_args()\n"
    )
    done = subprocess.run([sys.executable, "-c", HARNESS, str(bad)], capture_output=True,
                          text=True, timeout=60, check=True)  # fmt: skip
    entry = json.loads(done.stdout)[str(bad)]
    assert entry["problems"] == [
        "bad.py: description 'Does a thing to' is not a whole sentence",
        "bad.py --quiet-default: default 3 not shown",
        "bad.py --bare: no help",
    ]


@pytest.mark.parametrize("name", sorted(p.name for p in SCRIPTS.glob("*.sh")))
def test_shell_scripts_print_their_usage(name):
    done = subprocess.run(["bash", str(SCRIPTS / name), "--help"], capture_output=True,
                          text=True, timeout=30, check=False)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "Usage: scripts/" + name in done.stdout
    assert "[setup]" not in done.stdout  # help only: nothing installed or run


def test_ldp_subcommands_have_help_and_show_their_defaults(tmp_path):
    entry_point = tmp_path / "ldp_help.py"
    entry_point.write_text(
        "if __name__ == '__main__':\n    from ldp_core.cli import main\n    main(['--help'])\n"
    )
    done = subprocess.run([sys.executable, "-c", HARNESS, str(entry_point)], cwd=REPO,
                          capture_output=True, text=True, timeout=120, check=True)  # fmt: skip
    entry = json.loads(done.stdout)[str(entry_point)]
    assert entry["error"] is None and entry["parsers"] >= 5  # ldp and its subcommands
    assert entry["problems"] == []
