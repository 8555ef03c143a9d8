"""Atomic writes: content, permissions of an ordinary file, nothing left behind on failure."""

from __future__ import annotations

import os
import stat

import pytest

from planner.errors import InputError
from planner.io.files import atomic_write


@pytest.mark.parametrize("content", ["text é\n", b"\x00\x01binary"])
def test_writes_the_content_and_creates_the_folder(tmp_path, content):
    path = atomic_write(tmp_path / "sub" / "f.out", content)
    data = path.read_bytes()
    assert data == (content if isinstance(content, bytes) else content.encode("utf-8"))


def test_callable_writer_and_replace(tmp_path):
    path = tmp_path / "r.json"
    atomic_write(path, "old")
    atomic_write(path, lambda fh: fh.write("new"))
    assert path.read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]


def test_permissions_follow_the_umask_not_mkstemp(tmp_path):
    old = os.umask(0o022)
    try:
        path = atomic_write(tmp_path / "report.json", "{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_a_failing_writer_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "keep.txt"
    atomic_write(path, "intact")

    def boom(fh):
        fh.write("partial")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(path, boom)
    assert path.read_text() == "intact"
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]


def test_a_file_where_the_folder_should_be_is_an_input_error(tmp_path):
    blocker = tmp_path / "report"
    blocker.write_text("a file, not a folder")
    with pytest.raises(InputError, match=r"cannot write .*report/report\.json") as info:
        atomic_write(blocker / "report.json", "{}")
    assert info.value.item == str(blocker / "report.json")
    with pytest.raises(InputError, match="cannot write"):
        atomic_write(tmp_path, "a folder is not a file")
