"""Atomic writes: the destination is either the old file or the complete new one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from guidance.io.atomic import atomic_open, atomic_path


def test_atomic_open_replaces_on_success(tmp_path: Path) -> None:
    dest = tmp_path / "sub" / "a.txt"
    with atomic_open(dest) as fh:
        fh.write("hello")
    assert dest.read_text() == "hello"
    assert [p.name for p in dest.parent.iterdir()] == ["a.txt"]


def test_atomic_open_keeps_old_file_on_error(tmp_path: Path) -> None:
    dest = tmp_path / "a.txt"
    dest.write_text("old")
    with pytest.raises(RuntimeError), atomic_open(dest) as fh:
        fh.write("partial")
        raise RuntimeError("crash mid-write")
    assert dest.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_atomic_path_with_numpy(tmp_path: Path) -> None:
    dest = tmp_path / "x.npz"
    with atomic_path(dest) as tmp:
        np.savez(tmp, a=np.arange(3))
    np.testing.assert_array_equal(np.load(dest)["a"], np.arange(3))


def test_atomic_files_get_ordinary_permissions(tmp_path: Path) -> None:
    """A new file is readable by others as with open() (0666 minus the umask), not 0600 as
    mkstemp makes it; a replaced file keeps its permissions."""
    import os

    mask = os.umask(0o022)
    try:
        dest = tmp_path / "p.txt"
        with atomic_open(dest) as fh:
            fh.write("x")
        assert dest.stat().st_mode & 0o777 == 0o644
        os.chmod(dest, 0o600)
        with atomic_open(dest) as fh:
            fh.write("y")
        assert dest.stat().st_mode & 0o777 == 0o600
    finally:
        os.umask(mask)
