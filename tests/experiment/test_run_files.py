"""Writes into a user's folder never leave it: a symbolic or hard link planted at a file's name
is replaced, never written through, and an output folder that is a symbolic link is refused."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ugvbench.experiment.run_files import WriteError, atomic_write_bytes, check_writable


def _victim(tmp_path: Path) -> Path:
    victim = tmp_path / "elsewhere" / "victim.txt"
    victim.parent.mkdir()
    victim.write_text("precious")
    return victim


def test_a_link_planted_at_a_files_name_is_replaced_not_written_through(tmp_path):
    victim = _victim(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.parquet").symlink_to(victim)
    os.link(victim, out / "b.parquet")  # a hard link: one file with two names
    atomic_write_bytes(out / "a.parquet", b"new a")
    atomic_write_bytes(out / "b.parquet", b"new b")
    assert victim.read_text() == "precious"
    assert not (out / "a.parquet").is_symlink() and (out / "a.parquet").read_bytes() == b"new a"
    assert (out / "b.parquet").read_bytes() == b"new b" and victim.stat().st_nlink == 1


def test_an_output_folder_that_is_a_symbolic_link_is_refused(tmp_path):
    victim = _victim(tmp_path)
    out = tmp_path / "out"
    out.symlink_to(victim.parent, target_is_directory=True)
    with pytest.raises(WriteError, match=r"out: a symbolic link \(to .*elsewhere\).*remove"):
        check_writable(out)
    with pytest.raises(WriteError, match=r"out: a symbolic link"):
        atomic_write_bytes(out / "victim.txt", b"overwritten")
    assert victim.read_text() == "precious"
    assert sorted(p.name for p in victim.parent.iterdir()) == ["victim.txt"]  # no temp file
