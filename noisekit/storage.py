"""Files that are never half-written: atomic writes and SHA-256 digests.

Foundation module, below every layer (imports nothing of noisekit): the sweep cache
(:mod:`noisekit.study.sweep`), the table files and pages (:mod:`noisekit.report`) and the CLI
all write through :func:`write_text_atomic` or :func:`atomic_write`.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["atomic_write", "write_text_atomic", "file_sha256", "check_output_folder"]


def atomic_write(path, write) -> Path:
    """Call ``write(tmp)`` on a temporary sibling of ``path``, then rename it onto ``path``.

    A reader sees the old file or the new one, never a partial file; the parent folder is
    created if needed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and a rename (never half-written)."""
    return atomic_write(path, lambda p: p.write_text(text))


def file_sha256(path) -> str:
    """Hex SHA-256 of the bytes of the file at ``path``."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def check_output_folder(path, name: str = "out") -> Path:
    """Return ``path`` as a Path if it is (or can be created as) a writable folder.

    Refuses a path that is an existing file, or whose nearest existing ancestor is not a
    writable folder, before any work is done; the folder itself is created only by a write.
    """
    if not isinstance(path, (str, os.PathLike)) or not str(path).strip():
        raise ValueError(f"{name} must be a folder path; got {path!r}")
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{name} must be a folder; {folder} is a file")
    ancestor = folder.absolute()
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir() or not os.access(ancestor, os.W_OK | os.X_OK):
        raise ValueError(f"{name}: cannot write under {ancestor} (not a writable folder)")
    return folder
