"""Atomic writes: an error midway leaves the earlier file intact."""

from __future__ import annotations

import pytest

from planner.exceptions import InputError
from planner.io import atomic_write_text, write_csv


def test_write_then_read_back(tmp_path):
    path = write_csv(tmp_path / "a.csv", ["x", "y"], [[1.0, 2.5], [0.1, 1e-300]])
    assert path.read_text() == "x,y\n1.0,2.5\n0.1,1e-300\n"


def test_interrupted_write_keeps_the_earlier_file(tmp_path):
    target = tmp_path / "a.csv"
    target.write_text("earlier\n")

    def rows():
        yield [1.0, 2.0]
        raise RuntimeError("interrupted while producing rows")

    with pytest.raises(RuntimeError, match="interrupted"):
        write_csv(target, ["x", "y"], rows())
    assert target.read_text() == "earlier\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv"]  # no temporary left


def test_a_failing_rename_keeps_the_earlier_file(tmp_path, monkeypatch):
    target = tmp_path / "a.txt"
    target.write_text("earlier")

    def broken(*_args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("planner.io.os.replace", broken)
    with pytest.raises(InputError, match="No space left"):
        atomic_write_text(target, "new")
    assert target.read_text() == "earlier"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_missing_folder_is_refused(tmp_path):
    with pytest.raises(InputError, match="existing folder"):
        atomic_write_text(tmp_path / "missing" / "a.txt", "x")


def test_written_files_get_ordinary_permissions(tmp_path):
    import os

    umask = os.umask(0o022)
    try:
        path = atomic_write_text(tmp_path / "a.txt", "x")
    finally:
        os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o644
