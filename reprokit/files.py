"""Files that are never half-written, their SHA-256, and output paths checked before work.

One implementation of each, for every package above: the stored tables
(:mod:`reprokit.tables`), the task runner's entries (:mod:`reprokit.tasks`), the figures
and pages of ``flowdata`` and ``noisekit`` write through :func:`atomic_write`.

* :func:`atomic_write`: ``write(tmp)`` on a ``<name>.partial<pid>`` sibling, then a rename
  onto the path (optionally after an fsync): a reader sees the old file or the new one,
  never a partial file; :func:`write_atomic` (bytes, fsync) and :func:`write_text_atomic`
  (UTF-8 text) on top of it;
* :func:`file_sha256`: the hex SHA-256 of a file's bytes;
* :func:`check_output_files` and :func:`check_output_folder`: refuse, before any work, an
  output path that cannot be written (``ValueError`` naming the option);
* :func:`path_argument`: a path given to a public function, refused with a ``ValueError``
  naming the parameter when it is not a non-empty ``str`` or ``os.PathLike``;
* :func:`is_inside`: whether a path lies in a folder (both resolved: symbolic links and
  ``..`` followed), the test of an output that would land inside an installed package.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["atomic_write", "write_atomic", "write_text_atomic", "file_sha256",
           "check_output_files", "check_output_folder", "path_argument", "is_inside"]


def atomic_write(path, write, *, fsync: bool = False) -> Path:
    """Call ``write(tmp)`` on the sibling ``<name>.partial<pid>`` of ``path``, then rename it
    onto ``path`` (after an fsync of its bytes if ``fsync``); returns ``path`` as a Path.

    A reader sees the old file or the new one, never a partial file; the parent folder is
    created if needed, and the temporary file is removed if ``write`` fails.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.partial{os.getpid()}")
    try:
        write(tmp)
        if fsync:
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_atomic(path, data: bytes) -> Path:
    """Write the bytes ``data`` to ``path`` atomically and durably (:func:`atomic_write`
    with fsync)."""
    return atomic_write(path, lambda p: p.write_bytes(data), fsync=True)


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic_write`)."""
    return atomic_write(path, lambda p: p.write_bytes(text.encode("utf-8")))


def file_sha256(path) -> str:
    """Hex SHA-256 of the bytes of the file at ``path``."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def _check_writable_below(folder, name: str) -> None:
    """Raise ValueError (naming ``name``) unless the nearest existing ancestor of ``folder``
    (itself, if it exists) is a writable directory."""
    ancestor = Path(folder).absolute()
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ValueError(f"{name}: {str(ancestor)!r} is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ValueError(f"{name}: directory {str(ancestor)!r} is not writable")


def check_output_files(files, folder, name: str) -> None:
    """Raise ValueError (naming ``name``) unless each of ``files`` that exists is a regular
    file and files can be written in ``folder`` (created by the write if need be)."""
    for f in files:
        if Path(f).exists() and not Path(f).is_file():
            raise ValueError(f"{name}: {str(f)!r} exists and is not a regular file")
    _check_writable_below(folder, name)


def check_output_folder(path, name: str = "out") -> Path:
    """Return ``path`` as a Path if it is (or can be created as) a writable folder.

    Refuses a path that is an existing file, or whose nearest existing ancestor is not a
    writable folder, before any work is done; the folder itself is created only by a write.
    """
    folder = path_argument(path, name, what="a folder path")
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{name} must be a folder; {folder} is a file")
    _check_writable_below(folder, name)
    return folder


def path_argument(value, name: str, default=None, what: str = "a file or folder path"
                  ) -> Path:
    """``value`` as a Path (``default`` where ``value`` is None); a ``ValueError`` saying
    ``name`` must be ``what`` unless it is a non-empty ``str`` or ``os.PathLike``."""
    if value is None and default is not None:
        return Path(default)
    if not isinstance(value, (str, os.PathLike)) or not str(value).strip():
        raise ValueError(f"{name} must be {what} (str or os.PathLike), got {value!r}")
    return Path(value)


def is_inside(path, folder) -> bool:
    """Whether ``path`` is ``folder`` or lies below it, both made absolute and resolved
    (symbolic links of their existing parts followed, ``..`` removed)."""
    return Path(path).resolve().is_relative_to(Path(folder).resolve())
