"""Signals that stop a run: Ctrl-C and SIGTERM end it in about a second, keeping what is
done, and worker processes end with their parent.

* :func:`stop_on_signals`: within the block SIGTERM stops the run as Ctrl-C does (a
  ``KeyboardInterrupt``); the command lines run in it (:func:`reprokit.cli.run_command`),
  which print one line and exit with 128 + the signal number.
* :class:`Interrupted`: the ``KeyboardInterrupt`` that a run raises when a signal stops it,
  with the signal and what is kept (:func:`interrupted` makes one from a caught
  ``KeyboardInterrupt``); the task runner (:mod:`reprokit.tasks`) says how many tasks are
  done and kept.
* Worker processes: Ctrl-C in a terminal reaches the whole process group, the workers too.
  They ignore it (:func:`ignore_sigint`, run by the pool's initializer; the process is
  started with SIGINT blocked, :func:`sigint_blocked`, so that the interval before the
  initializer is covered as well) and the parent decides: it ends them at once and keeps
  the entries they wrote (:func:`reprokit.tasks.worker_pool`). A worker whose parent is
  killed (SIGKILL) ends itself (``reprokit.tasks.PARENT_POLL``).
* :func:`signals_ignored`: the few lines of cleanup that a second Ctrl-C must not cut short.
"""

from __future__ import annotations

import _thread
import signal
import sys
import threading
import time
from contextlib import contextmanager

__all__ = ["Interrupted", "interrupted", "exit_status", "stop_on_signals", "signals_ignored",
           "sigint_blocked", "ignore_sigint"]

_NAMES = {signal.SIGINT: "Ctrl-C", signal.SIGTERM: "SIGTERM"}


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal. ``kept``: what is done and kept (e.g. "3 of 12 designs done
    and kept in out/.cache/sweep"); ``signum``: the signal (SIGINT for Ctrl-C);
    ``resumable``: a rerun resumes from what is kept. ``str``: the one line to print."""

    def __init__(self, kept: str = "", signum: int = signal.SIGINT, resumable: bool = False):
        super().__init__(kept)
        self.kept, self.signum, self.resumable = kept, int(signum), bool(resumable)

    def __str__(self) -> str:
        try:
            name = _NAMES.get(self.signum) or signal.Signals(self.signum).name
        except ValueError:
            name = f"signal {self.signum}"
        return (f"interrupted ({name})" + (f": {self.kept}" if self.kept else "")
                + ("; rerun to resume" if self.resumable else ""))


def interrupted(exc: BaseException, kept: str = "", resumable: bool = False) -> Interrupted:
    """The :class:`Interrupted` for the caught ``KeyboardInterrupt`` ``exc`` (its signal;
    Ctrl-C unless it says otherwise), saying what is ``kept``; ``exc`` itself if it already
    says so and no ``kept`` is given. The interruption is then known to be handled (no
    repeat, :func:`stop_on_signals`)."""
    _pending.clear()
    if isinstance(exc, Interrupted) and not kept:
        return exc
    return Interrupted(kept, getattr(exc, "signum", signal.SIGINT), resumable)


def exit_status(exc: BaseException) -> int:
    """128 + the signal that stopped the run (130 for Ctrl-C, 143 for SIGTERM)."""
    return 128 + getattr(exc, "signum", signal.SIGINT)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _restore(signum: int, handler) -> None:
    signal.signal(signum, signal.SIG_DFL if handler is None else handler)


#: Seconds after which a stop that has not been seen handled is raised again.
REPEAT_SECONDS = 0.5


class _Pending:
    """The signal whose stop is raised but not yet seen handled (main thread's view), and
    the thread that raises it again meanwhile. An exception raised by a signal handler that
    runs inside a C callback into Python (numba's compiler: llvmlite's object-cache hook;
    a ``__del__``) is dropped (``sys.unraisablehook``, which is told to stay quiet about
    it), and the work goes on; raised again a moment later, in ordinary code, it stops the
    run."""

    def __init__(self):
        self.signum = None
        self.repeated = False  # a repeat is tripped and its handler has not run yet
        self.lock = threading.RLock()

    def set(self, signum: int) -> None:
        with self.lock:
            start = self.signum is None
            self.signum = signum
        if start:
            threading.Thread(target=self._repeat, args=(signum,), name="repeat-stop",
                             daemon=True).start()

    def clear(self) -> None:
        with self.lock:
            self.signum = None

    def stale(self) -> bool:
        """True for the handler's run of a repeat tripped before the stop was seen handled
        (to be dropped); resets the mark."""
        with self.lock:
            stale, self.repeated = self.repeated and self.signum is None, False
        return stale

    def _repeat(self, signum: int) -> None:
        while True:
            time.sleep(REPEAT_SECONDS)
            with self.lock:  # never after clear(): the handler is still ours here
                if self.signum != signum:
                    return
                self.repeated = True
                _thread.interrupt_main(signum)


_pending = _Pending()


@contextmanager
def stop_on_signals():
    """Within the block, Ctrl-C and SIGTERM raise :class:`Interrupted` (with the signal) in
    the main thread, and raise it again every ``REPEAT_SECONDS`` until it is seen handled
    (:func:`interrupted`, :func:`signals_ignored`, the end of the block): a stop raised where
    it is dropped (inside a C callback) is not lost. Ctrl-C keeps an inherited SIG_IGN (a
    background job) or another program's handler; the previous handlers are restored
    after. Outside the main thread (where Python runs no signal handler) it does nothing."""
    if not _main_thread():
        yield
        return

    def stop(signum, frame):
        if not _pending.stale():
            _pending.set(signum)
            raise Interrupted(signum=signum)

    def unraisable(info):  # a dropped stop is raised again, not reported
        if not isinstance(info.exc_value, Interrupted):
            hook(info)

    previous = {signal.SIGTERM: signal.signal(signal.SIGTERM, stop)}
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, stop)
    hook, sys.unraisablehook = sys.unraisablehook, unraisable
    try:
        yield
    finally:
        _pending.clear()
        for signum, handler in previous.items():
            _restore(signum, handler)
        sys.unraisablehook = hook


@contextmanager
def signals_ignored(signums=(signal.SIGINT, signal.SIGTERM)):
    """Within the block, ``signums`` are ignored (the main thread's handlers; restored
    after): for the cleanup after an interruption, which must not be cut short (and is the
    interruption seen handled, :func:`stop_on_signals`)."""
    if not _main_thread():
        yield
        return
    _pending.clear()
    previous = {s: signal.signal(s, signal.SIG_IGN) for s in signums}
    try:
        yield
    finally:
        for s, handler in previous.items():
            _restore(s, handler)


@contextmanager
def sigint_blocked():
    """Within the block, SIGINT is blocked in the calling thread (delivered later, not lost):
    a process started here inherits the mask and starts with SIGINT blocked."""
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - not POSIX
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def ignore_sigint() -> None:
    """In a worker process: ignore SIGINT (a pending one is discarded) and unblock it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
