"""The resumable task runner of every pipeline: keyed, checksummed entries and one place
that starts worker processes.

A pipeline is a list of independent tasks ``(ident, args)`` and a module-level function
``func(*args)`` returning a JSON-able record. :func:`run_tasks` runs the tasks that have no
valid entry yet and returns every record, decoded from the same JSON bytes that were stored,
so a record read back from the cache is bit-identical to a fresh one.

* **Key** (:func:`task_key`): SHA-256 of the format name, the pipeline's explicit settings,
  the versions of the packages that compute (numpy, scipy, ... and the caller's own), and a
  code fingerprint of the modules that compute the records (:mod:`reprokit.fingerprint`:
  the syntax tree without docstrings and comments). Other settings or other code never read
  each other's entries; an edit to prose keeps them.
* **Entries** (:class:`TaskStore`): ``<folder>/<prefix>_<ident>.json``, one JSON header line
  (format, key, id, payload length, SHA-256) then the payload. An entry is used only if all
  of these match; anything else is recomputed with a warning, never trusted and never
  blocking (a folder in an entry's place is moved aside). Writes are atomic
  (:func:`reprokit.files.write_atomic`: a ``.partial<pid>`` sibling, fsync, rename);
  partial files of killed runs are removed.
* **Back ends** (:func:`run_tasks`): ``workers`` >= 1 spawned processes (:func:`worker_pool`),
  each started with one BLAS thread, so the records are bit-identical for any worker count
  and order of completion; ``scheduler``: a Dask cluster; ``workers=0``: in this process,
  as it is (for debugging and quick checks). A process limited to one BLAS thread after
  start-up is not the same as one started so: OpenBLAS then takes other code paths, and
  the last bits differ (measured on 4 solves of the sample set's recipe: v_x by up to
  3e-13 um/s, the patterns by 2e-14 Pa), which is why even one worker is a spawned
  process. An optional tqdm progress bar.

Records are written by the process that computed them, so a run killed midway keeps every
finished task, and the next run resumes. Ctrl-C or SIGTERM (:mod:`reprokit.signals`) stops a
run at once: the workers are ended, not waited for, and :func:`run_tasks` raises
:class:`reprokit.signals.Interrupted` saying how many tasks are done and kept.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections.abc import Callable, Iterable, Sequence
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .files import write_atomic
from .fingerprint import code_fingerprint, import_closure
from .signals import ignore_sigint, interrupted, sigint_blocked, signals_ignored

__all__ = ["EntryError", "TaskStore", "task_key", "plain", "encode_record", "run_tasks",
           "worker_pool", "submit_task", "single_threaded_workers", "THREAD_VARS",
           "check_scheduler", "scheduler_client", "SCHEDULER_SCHEMES", "CONNECT_TIMEOUT",
           "kept_entries", "interrupted_run"]

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
SCHEDULER_SCHEMES = ("tcp://", "tls://", "inproc://", "ucx://", "ws://", "wss://")
#: Seconds to wait for a Dask scheduler before giving up with a clear error.
CONNECT_TIMEOUT = 10
#: Packages whose version is part of every key (they do the arithmetic).
KEY_PACKAGES = ("numpy", "scipy")


class EntryError(ValueError):
    """A cache entry is unreadable, damaged or belongs to another run."""


def task_key(fmt: str, settings: dict, roots: Iterable[str], versions: dict | None = None,
             packages: Iterable[str] | None = None) -> str:
    """SHA-256 (hex) of a run: its format name, explicit ``settings`` (JSON-able), the
    versions of ``KEY_PACKAGES`` and of ``versions`` (e.g. the caller's package), and the
    code fingerprint of the modules that ``roots`` (the modules defining the task
    functions) import within ``packages`` (default: the roots' top-level packages and
    reprokit; :func:`reprokit.fingerprint.import_closure`)."""
    from importlib.metadata import version

    roots = tuple(roots)
    if packages is None:
        packages = {r.split(".")[0] for r in roots} | {"reprokit"}
    blob = {"format": fmt, "settings": plain(settings),
            "versions": {**{p: version(p) for p in KEY_PACKAGES}, **(versions or {})},
            "code": code_fingerprint(import_closure(roots, packages))}
    return hashlib.sha256(json.dumps(blob, sort_keys=True).encode()).hexdigest()


def plain(v):
    """``v`` with numpy scalars and arrays turned into Python numbers and lists (bools kept),
    tuples into lists and dict keys into strings: what JSON stores."""
    if isinstance(v, np.ndarray):
        return [plain(x) for x in v.ravel()]
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if isinstance(v, dict):
        return {str(k): plain(x) for k, x in v.items()}
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v)
    return v


def encode_record(record) -> bytes:
    """The strict JSON bytes of ``record`` (:func:`plain`; NaN refused; floats in shortest
    round-trip form)."""
    return json.dumps(plain(record), allow_nan=False, separators=(",", ":")).encode()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _move_aside(path: Path) -> Path:
    """Rename the folder ``path`` to the first free ``<name>.broken-<pid>[-k]`` beside it
    (never onto an earlier one: a process id recurs, in a container on every run)."""
    for k in range(1000):
        aside = path.with_name(f"{path.name}.broken-{os.getpid()}" + (f"-{k}" if k else ""))
        if not os.path.lexists(aside):
            os.rename(path, aside)
            return aside
    raise OSError(f"cannot move the folder {path} aside: 1000 earlier copies are there")


@dataclass(frozen=True)
class TaskStore:
    """The checksummed entries of one keyed run in ``folder`` (module docstring).

    ``fmt``: the entry format name; ``key``: the run's :func:`task_key`; ``prefix``: entry
    file names ``<prefix>_<ident>.json``; ``label``: the command named in warnings.
    """

    folder: Path
    fmt: str
    key: str
    prefix: str = "task"
    label: str = "task runner"

    def path(self, ident) -> Path:
        """``<folder>/<prefix>_<ident>.json`` (an integer ident with at least 5 digits)."""
        name = f"{ident:05d}" if isinstance(ident, int) else str(ident)
        return Path(self.folder) / f"{self.prefix}_{name}.json"

    def open(self) -> TaskStore:
        """Create the folder (OSError naming it) and remove partial files of dead runs; once
        per store (a caller that runs one task at a time, the curved path's right-hand
        sides, does not scan the folder on every call)."""
        if self.__dict__.get("_opened"):
            return self
        folder = Path(self.folder)
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OSError(f"cannot create the cache directory {folder}: "
                          f"{exc.strerror or exc}") from exc
        for f in folder.glob(f"{self.prefix}_*.json.partial*"):
            pid = f.name.rsplit(".partial", 1)[1]
            if pid.isdigit() and not _pid_alive(int(pid)):
                if f.is_dir() and not f.is_symlink():
                    _move_aside(f)  # a folder of that name, not a writer's file
                else:
                    f.unlink(missing_ok=True)
        object.__setattr__(self, "_opened", True)
        return self

    def encode(self, ident, payload: bytes) -> bytes:
        head = {"format": self.fmt, "key": self.key, "id": ident, "bytes": len(payload),
                "sha256": hashlib.sha256(payload).hexdigest()}
        return json.dumps(head, sort_keys=True).encode() + b"\n" + payload

    def write(self, ident, payload: bytes) -> None:
        write_atomic(self.path(ident), self.encode(ident, payload))

    def read(self, ident):
        """The decoded payload of ``ident``'s entry; EntryError (saying what is wrong)
        unless its header parses and its format, key, id, length and SHA-256 match."""
        try:
            data = self.path(ident).read_bytes()
        except OSError as exc:
            raise EntryError(f"unreadable ({exc.strerror or exc})") from exc
        head_raw, sep, payload = data.partition(b"\n")
        if not sep:
            raise EntryError("has no header line (truncated or foreign file)")
        try:
            head = json.loads(head_raw)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise EntryError(f"has an unreadable header ({exc})") from exc
        if not isinstance(head, dict):
            raise EntryError("has a header that is not a JSON object")
        for name, want in (("format", self.fmt), ("key", self.key), ("id", ident)):
            if head.get(name) != want:
                raise EntryError(f"has {name} {head.get(name)!r}, expected {want!r}")
        digest = head.get("sha256")
        if not isinstance(digest, str) or len(digest) != 64:
            raise EntryError("has no SHA-256 checksum in its header")
        if head.get("bytes") != len(payload):
            raise EntryError(f"holds {len(payload)} payload bytes, header says "
                             f"{head.get('bytes')!r} (truncated or extended)")
        if hashlib.sha256(payload).hexdigest() != digest:
            raise EntryError("fails its SHA-256 check (altered payload)")
        return json.loads(payload)

    def load(self, idents: Iterable, check: Callable | None = None) -> tuple[dict, list]:
        """``(records, todo)``: the decoded payload of every ident with a valid entry (and,
        if given, ``check(payload)`` true), and the others in order. A refused entry is
        reported with a warning naming ``label`` and removed (a folder in its place is moved
        aside to ``<name>.broken-<pid>``, not deleted)."""
        records, todo = {}, []
        for i in idents:
            path = self.path(i)
            if not os.path.lexists(path):
                todo.append(i)
                continue
            try:
                rec = self.read(i)
                if check is not None and not check(rec):
                    raise EntryError("holds a payload of another shape")
                records[i] = rec
            except EntryError as exc:
                warnings.warn(f"{self.label}: cache entry {path} {exc}; recomputing it",
                              stacklevel=3)
                if path.is_dir() and not path.is_symlink():
                    _move_aside(path)
                else:
                    path.unlink(missing_ok=True)
                todo.append(i)
        return records, todo


@contextmanager
def single_threaded_workers():
    """Within the block, processes started from here get one BLAS/OpenMP thread each
    (``THREAD_VARS`` = "1", read by a spawned child at start-up); restored afterwards."""
    saved = {v: os.environ.get(v) for v in THREAD_VARS}
    try:
        os.environ.update(dict.fromkeys(THREAD_VARS, "1"))
        yield
    finally:
        for v, val in saved.items():
            if val is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = val


#: Seconds between a worker's checks that its parent process still exists.
PARENT_POLL = 1.0


def _exit_with_parent(parent: int) -> None:
    """Pool initializer: ignore Ctrl-C (it reaches the whole process group; the parent
    decides, and ends its workers), a daemon thread ends this worker once its parent is
    gone (the worker is then re-parented, so ``os.getppid()`` changes), and a worker that the
    pool shuts down leaves without the interpreter's teardown (:func:`_leave`)."""
    import atexit
    import threading
    import time

    ignore_sigint()

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()
    atexit.register(_leave)


def _leave() -> None:
    """Exit a worker at once, at the start of the interpreter's teardown: by then the pool
    has shut it down and every result was sent (the worker writes its results and cache
    entries synchronously), and what the teardown would do, free every module and object
    (numba, matplotlib, pandas), only keeps the parent waiting: measured 2.8 s after the
    main job's tasks, against 0.1 s without it. The exit handlers registered later (by the
    libraries the tasks imported) have run already; those registered before the pool's
    initializer are skipped."""
    import sys

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    os._exit(0)


def _pool_class():
    from concurrent.futures import ProcessPoolExecutor

    class WorkerPool(ProcessPoolExecutor):
        """A process pool whose workers start with SIGINT blocked (their initializer then
        ignores it) and that can end its workers at once (:meth:`end_workers`)."""

        def submit(self, fn, /, *args, **kwargs):
            with sigint_blocked():  # the pool starts a worker here, at a submit
                return super().submit(fn, *args, **kwargs)

        def end_workers(self) -> None:
            """SIGKILL every worker (a task in progress is lost, its entry not written)."""
            for proc in list((self._processes or {}).values()):
                try:
                    proc.kill()
                except (OSError, ValueError):  # already gone, or closed
                    pass

    return WorkerPool


@contextmanager
def worker_pool(workers: int):
    """A pool of ``workers`` spawned processes with one BLAS thread each: the one place in
    the toolkit that starts worker processes.

    Spawned, not forked, so a worker starts from a clean interpreter whatever threads this
    process runs; one BLAS thread, because the tasks are small matrix work for which a
    threaded BLAS on top of process parallelism only oversubscribes the cores. On an error
    the queued tasks are cancelled and the running ones finish (and store their entries)
    before the pool is shut down. On Ctrl-C or SIGTERM (a ``KeyboardInterrupt``) the workers
    are ended at once (SIGKILL; what they stored is kept; the workers themselves ignore the
    Ctrl-C that a terminal sends to the whole process group). A worker whose parent is gone
    (killed, by SIGKILL too) ends itself within ``PARENT_POLL`` seconds instead of computing
    for nobody; a worker shut down with the pool exits without the interpreter's teardown
    (:func:`_leave`), which the pool's shutdown would wait for.
    """
    import multiprocessing as mp

    # the pool starts its processes at the first submit, not here: the thread variables stay
    # set for the pool's whole life (measured: unset by then, the results changed in the
    # last bits)
    with single_threaded_workers():
        pool = _pool_class()(max_workers=int(workers), mp_context=mp.get_context("spawn"),
                             initializer=_exit_with_parent, initargs=(os.getpid(),))
        try:
            try:
                yield pool
            except KeyboardInterrupt:
                raise
            except BaseException:
                pool.shutdown(wait=True, cancel_futures=True)
                raise
            pool.shutdown(wait=True)
        except KeyboardInterrupt:
            with signals_ignored():  # a second Ctrl-C does not cut the cleanup short
                pool.end_workers()
                pool.shutdown(wait=True, cancel_futures=True)
            raise


def _execute(func, args, store: TaskStore | None, ident, encode) -> bytes:
    """Run one task (in whichever process) and store its entry; returns its payload."""
    payload = (encode or encode_record)(func(*args))
    if store is not None:
        store.write(ident, payload)
    return payload


def submit_task(pool, func, ident, args: Sequence, store: TaskStore | None = None,
                encode: Callable | None = None):
    """Submit one task to a :func:`worker_pool` (which may run other work too); the future's
    result is the task's payload bytes (``json.loads`` decodes the record)."""
    return pool.submit(_execute, func, tuple(args), store, ident, encode)


def _bar(total: int, progress: bool, desc: str, unit: str):
    from tqdm.auto import tqdm

    return tqdm(total=total, disable=not progress, desc=desc, unit=unit)


def check_scheduler(scheduler, name: str = "scheduler") -> None:
    """Refuse (ValueError naming ``name``) anything but a Dask address of a known scheme
    or an object with ``submit`` (a ``distributed.Client``)."""
    if hasattr(scheduler, "submit"):
        return
    if not isinstance(scheduler, str) or not scheduler.startswith(SCHEDULER_SCHEMES):
        raise ValueError(f"{name} must be a Dask address starting with one of "
                         f"{', '.join(SCHEDULER_SCHEMES)} (or a distributed.Client); "
                         f"got {scheduler!r}")


def _connect(scheduler, name: str = "scheduler"):
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ValueError(f"{name} needs the optional dependency dask[distributed] "
                         "(pip install 'noisekit[cluster]')") from exc
    if isinstance(scheduler, Client):
        return scheduler, False
    check_scheduler(scheduler, name)
    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT), True
    except (OSError, TimeoutError) as exc:
        raise OSError(f"{name} {scheduler} is unreachable (no answer within "
                      f"{CONNECT_TIMEOUT} s): {exc}") from None


@contextmanager
def scheduler_client(scheduler, name: str = "scheduler"):
    """The ``distributed.Client`` of ``scheduler`` within the block: None for None, a Client
    as it is, an address connected here (and closed on exit). For a pipeline that connects
    before it writes anything: an unreachable scheduler fails first (OSError naming ``name``
    and the address, after ``CONNECT_TIMEOUT`` seconds)."""
    if scheduler is None:
        yield None
        return
    client, own = _connect(scheduler, name)
    try:
        yield client
    finally:
        if own:
            client.close()


def run_tasks(func: Callable, tasks: Sequence, *, store: TaskStore | None = None,
              workers: int = 1, scheduler=None, pool=None, progress: bool = False,
              desc: str = "", unit: str = "task", encode: Callable | None = None,
              check: Callable | None = None, resume: bool = True,
              prepare: Callable | None = None) -> dict:
    """Run ``func(*args)`` for every ``(ident, args)`` of ``tasks``; returns
    ``{ident: record}`` (each decoded from the payload bytes that were stored).

    ``store``: entries to resume from and to write (``resume=False``: the caller loaded them
    and passes only the tasks to run); ``workers``: processes of a :func:`worker_pool` (0:
    this process); ``pool``: an open :func:`worker_pool` to use instead (kept open, e.g.
    across the sequential calls of an integrator); ``scheduler``: a Dask address or
    ``distributed.Client`` (connected before any work, so an unreachable one fails first);
    ``encode(record) -> bytes``: a
    module-level encoder (default :func:`encode_record`); ``check(record) -> bool``: refuses
    a stored entry of the wrong shape; ``prepare(todo) -> {ident: args}``: argument
    replacements computed in this process for the tasks left to run (once connected).
    Tasks are idents in submission order; a failed task cancels the others and raises its
    exception. A dead worker raises ChildProcessError saying how much is cached. Ctrl-C or
    SIGTERM (a ``KeyboardInterrupt``) ends the workers at once and raises
    :class:`reprokit.signals.Interrupted` saying how many of the tasks are done and kept.
    """
    tasks = [(ident, tuple(args)) for ident, args in tasks]
    records: dict = {}
    todo = [ident for ident, _ in tasks]
    if store is not None:
        store.open()
        if resume:
            records, todo = store.load(todo, check)
    if not todo:
        return records
    try:
        client, own = (None, False) if scheduler is None else _connect(scheduler)
        try:
            args = dict(tasks)
            if prepare is not None:
                args.update(prepare(list(todo)))
            work = [(i, args[i]) for i in todo]
            if client is not None:
                _run_dask(client, func, work, store, encode, records, progress, desc, unit)
            elif pool is None and workers == 0:
                with _bar(len(work), progress, desc, unit) as bar:
                    for i, a in work:
                        records[i] = json.loads(_execute(func, a, store, i, encode))
                        bar.update()
            else:
                _run_pool(func, work, store, encode, records, min(workers, len(work)),
                          progress, desc, unit, pool)
        finally:
            if own:
                client.close()
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: say what is kept
        raise interrupted_run(exc, store, [i for i, _ in tasks], len(records), unit) from None
    return records


def kept_entries(store: TaskStore, idents: Iterable) -> int:
    """How many of ``idents`` have an entry in ``store`` (entries are written atomically,
    so one that exists is whole; :meth:`TaskStore.load` checks it when it is read)."""
    return sum(os.path.lexists(store.path(i)) for i in idents)


def _plural(unit: str) -> str:
    return unit[:-1] + "ies" if unit.endswith("y") else unit + "s"


def interrupted_run(exc: BaseException, store: TaskStore | None, idents: Sequence,
                    done: int = 0, unit: str = "task"):
    """The :class:`reprokit.signals.Interrupted` of a run of the tasks ``idents`` stopped by
    ``exc``: how many have an entry in ``store`` (a rerun resumes from them), or, without a
    store, how many were ``done`` (nothing is kept)."""
    units = _plural(unit)
    if store is None:
        return interrupted(exc, f"{done} of {len(idents)} {units} were done, none kept (no "
                                "cache)")
    return interrupted(exc, f"{kept_entries(store, idents)} of {len(idents)} {units} done "
                            f"and kept in {store.folder}", resumable=True)


def _run_pool(func, work, store, encode, records, workers, progress, desc, unit,
              pool=None) -> None:
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    n_before = len(records)
    try:
        with (nullcontext(pool) if pool is not None else worker_pool(workers)) as p, \
                _bar(len(work), progress, desc, unit) as bar:
            futures = {submit_task(p, func, i, a, store, encode): i for i, a in work}
            try:
                for fut in as_completed(futures):
                    records[futures[fut]] = json.loads(fut.result())
                    bar.update()
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
    except BrokenProcessPool as exc:
        where = f" are cached in {store.folder}" if store is not None else " were done"
        raise ChildProcessError(
            f"a worker process of {desc or 'the task runner'} died (killed or out of "
            f"memory); {len(records)} of {n_before + len(work)} tasks{where}: run the same "
            "command again to resume") from exc


def _run_dask(client, func, work, store, encode, records, progress, desc, unit) -> None:
    from distributed import as_completed

    futures = client.map(_execute, [func] * len(work), [a for _, a in work],
                         [store] * len(work), [i for i, _ in work], [encode] * len(work),
                         pure=False)
    index = {f.key: i for f, (i, _) in zip(futures, work, strict=True)}
    with _bar(len(work), progress, f"{desc} (dask)", unit) as bar:
        for fut in as_completed(futures):
            records[index[fut.key]] = json.loads(fut.result())
            bar.update()
