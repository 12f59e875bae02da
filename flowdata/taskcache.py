"""Checksummed per-task cache entries of the resumable pipelines (``generate``,
``sensitivities``): one header line (format, run key, task identifier, payload length,
SHA-256) then the JSON payload; atomic writes; clean-up after killed runs.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from contextlib import contextmanager
from pathlib import Path

__all__ = ["CacheEntryError", "encode_entry", "read_entry_payload", "write_atomic",
           "remove_stale_partials", "single_threaded_workers", "THREAD_VARS",
           "load_entries"]

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class CacheEntryError(ValueError):
    """A cache entry is unreadable, damaged or belongs to another run."""


def encode_entry(fmt: str, key: str, ident: tuple[str, int], payload: bytes) -> bytes:
    """Header line + payload; ``ident`` is the task's (name, value), e.g. ("task", 7)."""
    head = {"format": fmt, "key": key, ident[0]: int(ident[1]), "bytes": len(payload),
            "sha256": hashlib.sha256(payload).hexdigest()}
    return json.dumps(head, sort_keys=True).encode() + b"\n" + payload


def read_entry_payload(path: Path, fmt: str, key: str, ident: tuple[str, int]):
    """The decoded JSON payload of entry ``path`` for ``ident`` of run ``key``.

    Raises CacheEntryError (saying what is wrong) unless the header parses, its format, key,
    identifier, payload length and SHA-256 all match and the payload decodes.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise CacheEntryError(f"unreadable ({exc})") from exc
    head_raw, sep, payload = data.partition(b"\n")
    if not sep:
        raise CacheEntryError("has no header line (truncated or foreign file)")
    try:
        head = json.loads(head_raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CacheEntryError(f"has an unreadable header ({exc})") from exc
    if not isinstance(head, dict):
        raise CacheEntryError("has a header that is not a JSON object")
    for name, want in (("format", fmt), ("key", key), (ident[0], int(ident[1]))):
        if head.get(name) != want:
            raise CacheEntryError(f"has {name} {head.get(name)!r}, expected {want!r}")
    digest = head.get("sha256")
    if not isinstance(digest, str) or len(digest) != 64:
        raise CacheEntryError("has no SHA-256 checksum in its header")
    if head.get("bytes") != len(payload):
        raise CacheEntryError(f"holds {len(payload)} payload bytes, header says "
                              f"{head.get('bytes')!r} (truncated or extended)")
    if hashlib.sha256(payload).hexdigest() != digest:
        raise CacheEntryError("fails its SHA-256 check (altered payload)")
    try:
        return json.loads(payload)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:  # pragma: no cover - checksummed
        raise CacheEntryError(f"has an undecodable payload ({exc})") from exc


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` through a ``.partial<pid>`` sibling, fsync, then rename onto ``path``."""
    tmp = path.with_name(path.name + f".partial{os.getpid()}")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def remove_stale_partials(cache: Path, pattern: str) -> None:
    """Delete temporary files ``pattern`` + ``.partial<pid>`` in ``cache`` left by killed runs
    (their writer process no longer exists)."""
    for f in Path(cache).glob(pattern + ".partial*"):
        pid = f.name.rsplit(".partial", 1)[1]
        if pid.isdigit() and not _pid_alive(int(pid)):
            f.unlink(missing_ok=True)


@contextmanager
def single_threaded_workers():
    """Within the block, worker processes started from here get one BLAS/OpenMP thread each
    (``THREAD_VARS`` = "1", read by a spawned child at start-up), so a pipeline's output does
    not depend on threading and 2 workers do not oversubscribe 2 cores; the previous values
    are restored afterwards."""
    saved = {v: os.environ.get(v) for v in THREAD_VARS}
    try:
        for v in THREAD_VARS:
            os.environ[v] = "1"
        yield
    finally:
        for v, val in saved.items():
            if val is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = val


def load_entries(ids, path_of, read, label: str) -> tuple[dict, list]:
    """The finished tasks of a resumable run: ``(records, todo)``, records[i] = read(path, i)
    for every task i of ``ids`` whose entry ``path_of(i)`` exists and reads back, todo the
    others in the order of ``ids``. An entry that ``read`` refuses (CacheEntryError) is
    recomputed, with a warning naming ``label`` (the command), and removed (a directory in
    its place is moved aside to ``<name>.broken-<pid>``, not deleted)."""
    records, todo = {}, []
    for i in ids:
        path = path_of(i)
        if not os.path.lexists(path):
            todo.append(i)
            continue
        try:
            records[i] = read(path, i)
        except CacheEntryError as exc:
            warnings.warn(f"{label}: cache entry {path} {exc}; recomputing it", stacklevel=3)
            if path.is_dir() and not path.is_symlink():  # not ours to delete: move aside
                os.replace(path, path.with_name(f"{path.name}.broken-{os.getpid()}"))
            else:
                path.unlink(missing_ok=True)
            todo.append(i)
    return records, todo
