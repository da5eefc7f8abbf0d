"""Atomic file output that respects the umask, and modules loaded from a file path.

``write_atomic`` writes to a hidden temporary file beside the target and renames it over
the target, so a reader never sees half a file and a failure leaves neither a partial
target nor a stray temporary file. The temporary file is created with mode 0o666, which
the operating system reduces by the process umask (0o644 under the usual umask 022), as
``open(path, "w")`` would; ``tempfile.mkstemp`` would give 0o600 whatever the umask.

``module_from_path`` imports one Python file of a checkout that is not a package (the
Blender-side scripts load ``scripts/bake_blend.py``, the add-on loader of a checkout, and
the stand-in rigs ``tests/blender/rigs.py`` this way).
"""

from __future__ import annotations

import importlib.util
import os
import secrets
import sys
from pathlib import Path
from types import ModuleType

from .errors import DataError

_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)


def write_atomic(path: str | os.PathLike, data: str | bytes, what: str = "file") -> Path:
    """Write ``data`` to ``path`` atomically; creates parent folders; returns the path.

    ``data``: text (written as UTF-8, newlines as given) or bytes. ``what`` names the
    output in error messages (e.g. ``"results"``). Raises ``DataError`` when ``path`` is a
    folder or cannot be written; nothing is left behind then.
    """
    path = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    if path.is_dir():
        raise DataError(f"cannot write {what} to {path}: it is a folder, expected a file path")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
        fd = os.open(tmp, _FLAGS, 0o666)
    except OSError as exc:
        raise DataError(f"cannot write {what} to {path}: {exc}") from None
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(payload)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise DataError(f"cannot write {what} to {path}: {exc}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def module_from_path(name: str, path: str | os.PathLike) -> ModuleType:
    """The Python module in the file ``path``, run and registered as ``sys.modules[name]``
    (so that its classes pickle and its own imports of ``name`` find it)."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
