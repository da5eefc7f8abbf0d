"""Atomic writes: content, umask-respecting mode, and nothing left behind on failure."""

from __future__ import annotations

import os
import stat

import pytest

from ldp_core.errors import DataError
from ldp_core.fileio import write_atomic


@pytest.fixture
def umask():
    """Set the process umask for one test and restore it afterwards."""
    old = os.umask(0o022)
    os.umask(old)
    yield lambda mask: os.umask(mask)
    os.umask(old)


@pytest.mark.parametrize(("mask", "mode"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_mode_follows_the_umask(tmp_path, umask, mask, mode):
    umask(mask)
    path = write_atomic(tmp_path / "sub" / "a.json", "{}\n")
    assert stat.S_IMODE(path.stat().st_mode) == mode
    assert path.read_bytes() == b"{}\n"


def test_text_and_bytes_are_written_exactly_and_replace_the_old_file(tmp_path):
    path = tmp_path / "a.bvh"
    write_atomic(path, "old")
    write_atomic(path, b"HIERARCHY\r\nROOT \xc3\xa9\r\n")
    assert path.read_bytes() == b"HIERARCHY\r\nROOT \xc3\xa9\r\n"
    write_atomic(path, "é\r\n")
    assert path.read_bytes() == "é\r\n".encode()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bvh"]


def test_a_folder_as_target_is_refused_and_leaves_nothing(tmp_path):
    (tmp_path / "out").mkdir()
    with pytest.raises(DataError, match=r"cannot write results to .*out: it is a folder"):
        write_atomic(tmp_path / "out", "x", what="results")
    assert list((tmp_path / "out").iterdir()) == []


def test_failures_leave_no_temporary_file(tmp_path, monkeypatch):
    def fail(*args):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(DataError, match=r"cannot write file to .*b\.json: disk full"):
        write_atomic(tmp_path / "b.json", "x")

    def interrupt(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupt)
    with pytest.raises(KeyboardInterrupt):
        write_atomic(tmp_path / "b.json", "x")
    assert list(tmp_path.iterdir()) == []
