"""Atomic writes, checksums and output checks (reprokit.files)."""

import hashlib
import os

import pytest

from reprokit.files import (
    atomic_write,
    check_output_files,
    check_output_folder,
    file_sha256,
    write_atomic,
    write_text_atomic,
)


def test_a_failed_write_keeps_the_old_file_and_leaves_no_partial(tmp_path):
    path = tmp_path / "sub" / "f.txt"
    write_text_atomic(path, "old µm\n")
    assert path.read_bytes() == "old µm\n".encode()  # UTF-8 whatever the locale

    def fails(p):
        p.write_bytes(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write(path, fails, fsync=True)
    assert path.read_text(encoding="utf-8") == "old µm\n"
    assert sorted(p.name for p in path.parent.iterdir()) == ["f.txt"]
    assert write_atomic(path, b"new") == path and path.read_bytes() == b"new"
    assert sorted(p.name for p in path.parent.iterdir()) == ["f.txt"]


def test_file_sha256_is_the_digest_of_the_bytes(tmp_path):
    data = os.urandom(3 << 20)  # more than one read chunk
    (tmp_path / "b").write_bytes(data)
    assert file_sha256(tmp_path / "b") == hashlib.sha256(data).hexdigest()
    (tmp_path / "b").write_bytes(data[:-1])
    assert file_sha256(tmp_path / "b") != hashlib.sha256(data).hexdigest()


def test_output_checks_refuse_what_cannot_be_written(tmp_path):
    (tmp_path / "file").write_text("x")
    assert check_output_folder(tmp_path / "new" / "deeper", "--out") == \
        tmp_path / "new" / "deeper"
    for bad, match in ((tmp_path / "file", "--out must be a folder"),
                       (tmp_path / "file" / "below", "--out: .* is not a directory"),
                       ("  ", "--out must be a folder path"), (3, "--out must be a folder")):
        with pytest.raises(ValueError, match=match):
            check_output_folder(bad, "--out")
    (tmp_path / "dir.json").mkdir()
    with pytest.raises(ValueError, match="out: .*dir.json' exists and is not a regular file"):
        check_output_files([tmp_path / "dir.json"], tmp_path, "out")
    check_output_files([tmp_path / "file", tmp_path / "absent"], tmp_path / "a" / "b", "out")
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        with pytest.raises(ValueError, match="is not writable"):
            check_output_folder(ro / "x", "--out")
