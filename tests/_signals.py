"""What the signal tests share (issue 20, item 3): a command started in its own process
group, its worker processes, a signal to it or to its whole group (what Ctrl-C in a terminal
sends), and what it leaves behind. Linux only (``/proc``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Seconds within which a signalled command must have exited ("about a second", with room
#: for a loaded 2-core machine: measured 0.6-1.7 s there).
STOP_SECONDS = 5.0

HAS_PROC = Path("/proc/self/stat").exists()
needs_proc = pytest.mark.skipif(not HAS_PROC, reason="needs Linux /proc")


def env() -> dict:
    """This checkout first on the path (an editable install may point at another one)."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}


def _sigint_default():  # pragma: no cover - runs in the child, before exec
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(args, cwd) -> subprocess.Popen:
    """``python args...`` in a new session (its process group is its pid), output piped.
    Ctrl-C must reach it even when this process ignores SIGINT (a background job)."""
    reset = _sigint_default if signal.getsignal(signal.SIGINT) is signal.SIG_IGN else None
    return subprocess.Popen([sys.executable, *map(str, args)], cwd=cwd, env=env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=reset)


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, process group) of ``pid``, None if it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()
    return fields[0], int(fields[2])


def workers(pid: int) -> list[int]:
    """The spawned worker processes (multiprocessing's ``spawn_main``) of ``pid``."""
    try:
        kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return []
    found = []
    for k in kids:
        try:
            if b"spawn_main" in Path(f"/proc/{k}/cmdline").read_bytes():
                found.append(int(k))
        except OSError:
            pass
    return found


def ignores(pid: int, signum: int) -> bool:
    """Whether ``pid`` ignores ``signum`` (its SigIgn mask in /proc)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigIgn:"):
            return bool(int(line.split()[1], 16) >> (signum - 1) & 1)
    return False


def alive(pids) -> list[int]:
    return [p for p in pids if (s := _stat(p)) is not None and s[0] != "Z"]


def group(pgid: int) -> list[int]:
    """The live (not zombie) processes of the process group ``pgid``."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (s := _stat(int(entry.name))) is not None \
                and s[1] == pgid and s[0] != "Z":
            found.append(int(entry.name))
    return found


def wait_until(proc: subprocess.Popen, ready, timeout: float, what: str) -> None:
    """Poll ``ready()`` until it is true; fail (killing the group) if ``proc`` ends first or
    ``timeout`` seconds pass."""
    deadline = time.monotonic() + timeout
    while not ready():
        if proc.poll() is not None or time.monotonic() > deadline:
            kill_group(proc)
            out, err = proc.communicate()
            raise AssertionError(f"{what} did not happen (exit {proc.returncode}): "
                                 f"{err[-2000:]}")
        time.sleep(0.05)


def kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except OSError:
        pass


def interrupt(proc: subprocess.Popen, signum: int, to_group: bool):
    """Send ``signum`` to ``proc`` (or its whole group, as a terminal's Ctrl-C does); returns
    (exit status, seconds to exit, stdout, stderr, workers that were running). Fails if it
    does not exit within STOP_SECONDS; afterwards nothing of its group may be left."""
    running = workers(proc.pid)
    t0 = time.monotonic()
    (os.killpg if to_group else os.kill)(proc.pid, signum)
    try:
        out, err = proc.communicate(timeout=STOP_SECONDS)
    except subprocess.TimeoutExpired:
        kill_group(proc)
        out, err = proc.communicate()
        raise AssertionError(f"still running {STOP_SECONDS} s after signal {signum}: "
                             f"{err[-2000:]}") from None
    seconds = time.monotonic() - t0
    assert alive(running) == [], f"workers {alive(running)} outlived their parent"
    deadline = time.monotonic() + 3.0  # multiprocessing's resource tracker ends on its own
    while group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = group(proc.pid)
    kill_group(proc)
    assert left == [], f"processes {left} of the command's group are still running"
    print(f"signal {signal.Signals(signum).name} to the {'group' if to_group else 'process'}:"
          f" exit {proc.returncode} after {seconds:.2f} s")
    return proc.returncode, seconds, out, err, running


def one_line(err: str, start: str) -> str:
    """The single stderr line, which begins with ``start``; no traceback."""
    for word in ("Traceback", "KeyboardInterrupt", "BrokenPipeError", "IndexError"):
        assert word not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(start), err
    return lines[0]
