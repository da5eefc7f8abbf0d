"""One name per class, one copy per helper (issue 16, "A house whose rooms say what they
are"): the three predictor classes keep their own names (no class or alias called plain
``Predictor`` comes back), and the matrix-to-quaternion conversion exists once, in
``ldp_core/rotations.py``, which the add-on uses instead of a copy of its own."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SOURCES = sorted(
    p
    for folder in ("ldp_core", "blender_addon", "scripts")
    for p in (REPO / folder).rglob("*.py")
    if "__pycache__" not in p.parts
)


def _trees():
    for path in SOURCES:
        yield path.relative_to(REPO).as_posix(), ast.parse(path.read_text(encoding="utf-8"))


def _bound_names(tree: ast.AST) -> list[tuple[str, str]]:
    """(kind, name) of every class, function and module-level assignment of ``tree``."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            out.append(("class", node.name))
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            out.append(("def", node.name))
    for node in getattr(tree, "body", []):
        targets = node.targets if isinstance(node, ast.Assign) else []
        if isinstance(node, ast.AnnAssign | ast.AugAssign):
            targets = [node.target]
        out += [("name", t.id) for t in targets if isinstance(t, ast.Name)]
    return out


def test_no_class_or_alias_is_called_plain_predictor_and_each_predictor_name_is_unique():
    seen: dict[str, list[str]] = {}
    plain = []
    for where, tree in _trees():
        for kind, name in _bound_names(tree):
            if name == "Predictor":
                plain.append(f"{where}: {kind} Predictor")
            if kind == "class" and name.endswith("Predictor"):
                seen.setdefault(name, []).append(where)
    assert plain == []
    assert {name: files for name, files in seen.items() if len(files) > 1} == {}
    assert {"ScenePredictor", "LDPTrialPredictor", "TrialPredictor"} <= set(seen)


def test_matrix_to_quaternion_is_written_once_and_the_add_on_uses_it():
    import blender_addon.retarget as retarget
    from ldp_core import rotations

    copies = [
        f"{where}: {name}"
        for where, tree in _trees()
        for kind, name in _bound_names(tree)
        if kind == "def" and "quat" in name.lower() and ("matri" in name.lower() or "mat_" in name)
        and where != "ldp_core/rotations.py"
    ]  # fmt: skip
    assert copies == []
    assert retarget.matrix_to_quaternion is rotations.matrix_to_quaternion


def test_the_checks_see_a_copy(tmp_path):
    tree = ast.parse("class Predictor:\n    pass\n\ndef _matrix_to_quat(m):\n    return m\n")
    names = _bound_names(tree)
    assert ("class", "Predictor") in names and ("def", "_matrix_to_quat") in names
    assert ("name", "Predictor") in _bound_names(ast.parse("Predictor = object\n"))
