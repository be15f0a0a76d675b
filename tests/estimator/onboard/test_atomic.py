"""Atomic output files: whole or not at all, and as readable as any file the user writes."""

import os

import numpy as np
import pytest

from estimator.onboard.atomic import savez_atomic, write_atomic, write_text_atomic


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_the_file_follows_the_users_umask_and_leaves_no_temporary(tmp_path, umask):
    old = os.umask(umask)
    try:
        plain = tmp_path / "plain.txt"
        plain.write_text("x")
        atomic = write_text_atomic(tmp_path / "atomic.txt", "x")
    finally:
        os.umask(old)
    assert atomic.stat().st_mode & 0o777 == plain.stat().st_mode & 0o777 == 0o666 & ~umask
    assert sorted(p.name for p in tmp_path.iterdir()) == ["atomic.txt", "plain.txt"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    path = savez_atomic(tmp_path / "a.npz", x=np.arange(3))

    def broken(f):
        f.write(b"partial")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        write_atomic(path, broken)
    with np.load(path) as data:
        assert data["x"].tolist() == [0, 1, 2]
    assert [p.name for p in tmp_path.iterdir()] == ["a.npz"]
