"""atomic_write replaces the file by a rename: the inode changes and a reader in another process never
sees a partial file (a failed write keeping the old version is tests/test_files.py's)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

from planner.io.files import atomic_write

SIZE = 1 << 20  # 1 MiB: large enough that a non-atomic copy is observable mid-way


def _content(version: int) -> bytes:
    return bytes([version % 251 + 1]) * SIZE


def test_a_write_is_a_rename_the_inode_changes(tmp_path):
    path = tmp_path / "report.json"
    atomic_write(path, "first\n")
    before = os.stat(path)
    atomic_write(path, "second\n")
    after = os.stat(path)
    assert path.read_text() == "second\n"
    assert after.st_ino != before.st_ino  # a new file renamed into place, not the old one rewritten
    assert [p.name for p in tmp_path.iterdir()] == ["report.json"]  # no temporary left behind


def test_a_reader_in_another_process_never_sees_a_partial_file(tmp_path):
    path = tmp_path / "timeseries.bin"
    atomic_write(path, _content(0))
    reader = textwrap.dedent(
        f"""
        import os, sys
        path, size = {str(path)!r}, {SIZE}
        seen = bad = 0
        while not os.path.exists(path + ".done"):
            with open(path, "rb") as fh:
                data = fh.read()
            seen += 1
            if len(data) != size or data.count(data[:1]) != size:
                bad += 1
        print(seen, bad)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", reader], stdout=subprocess.PIPE, text=True)
    try:
        for version in range(1, 60):
            atomic_write(path, _content(version))
    finally:
        (tmp_path / "timeseries.bin.done").write_text("")
        out, _ = proc.communicate(timeout=60)
    seen, bad = (int(x) for x in out.split())
    assert seen > 0
    assert bad == 0, f"{bad} of {seen} reads saw a partial or mixed file"
    assert path.read_bytes() == _content(59)
