"""Atomic file output that respects the umask.

``write_atomic`` writes to a hidden temporary file beside the target and renames it over
the target, so a reader never sees half a file and a failure leaves neither a partial
target nor a stray temporary file. The temporary file is created with mode 0o666, which
the operating system reduces by the process umask (0o644 under the usual umask 022), as
``open(path, "w")`` would; ``tempfile.mkstemp`` would give 0o600 whatever the umask.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path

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
