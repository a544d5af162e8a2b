"""Atomic writes keep old files on failure and give new files normal permissions."""

from __future__ import annotations

import os

import pytest

from skyroute.common.atomic import atomic_write, atomic_write_text


def test_replaces_on_success_and_keeps_on_failure(tmp_path):
    path = tmp_path / "out.txt"
    atomic_write_text(path, "one")
    assert path.read_text() == "one"
    with pytest.raises(RuntimeError), atomic_write(path, "w") as fh:
        fh.write("half")
        raise RuntimeError("boom")
    assert path.read_text() == "one"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]  # no temp file left


def test_new_file_mode_follows_umask(tmp_path):
    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "a.txt", "x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o644


def test_existing_file_mode_is_kept(tmp_path):
    path = tmp_path / "b.txt"
    path.write_text("x")
    path.chmod(0o640)
    atomic_write_text(path, "y")
    assert path.stat().st_mode & 0o777 == 0o640


def test_missing_folder_is_a_clear_error(tmp_path):
    from skyroute import InvalidInputError

    with pytest.raises(InvalidInputError, match=r"folder .* does not exist"):
        atomic_write_text(tmp_path / "nope" / "x.txt", "x")
    with pytest.raises(InvalidInputError, match="is a folder"):
        atomic_write_text(tmp_path, "x")
