"""The one atomic write: content, no temporary left behind, file and folder fsynced."""

from __future__ import annotations

import os
import stat

import pytest

from learning import files


def test_write_atomic_bytes_and_callback_fsync_file_then_folder(tmp_path, monkeypatch):
    synced = []
    real = os.fsync

    def fsync(fd):
        synced.append("dir" if stat.S_ISDIR(os.fstat(fd).st_mode) else "file")
        real(fd)

    monkeypatch.setattr(files.os, "fsync", fsync)
    target = tmp_path / "a" / "b.bin"
    assert files.write_atomic(target, b"one") == target
    files.write_atomic(target, lambda fh: fh.write(b"two"))
    assert target.read_bytes() == b"two"
    assert synced == ["file", "dir", "file", "dir"]
    assert sorted(p.name for p in target.parent.iterdir()) == ["b.bin"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "x.bin"
    files.write_atomic(target, b"old")

    def broken(fh):
        fh.write(b"half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        files.write_atomic(target, broken)
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["x.bin"]
