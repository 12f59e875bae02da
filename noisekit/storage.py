"""Files that are never half-written: atomic writes and SHA-256 digests.

Foundation module, below every layer (imports nothing of noisekit): the sweep cache
(:mod:`noisekit.study.sweep`), the table files and pages (:mod:`noisekit.report`) and the CLI
all write through :func:`write_text_atomic` or :func:`atomic_write`.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["atomic_write", "write_text_atomic", "file_sha256"]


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
