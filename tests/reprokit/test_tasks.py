"""The task runner: keyed checksummed entries, resume, and the same records on every back
end (in process, a pool of spawned processes)."""

import json
import os
import time
import warnings

import numpy as np
import pytest

from reprokit.tasks import EntryError, TaskStore, encode_record, plain, run_tasks, task_key


def noisy_sum(seed: int, n: int) -> dict:
    """A task with a matrix product, so that BLAS runs: its record depends on the seed only."""
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((n, n))
    return {"seed": seed, "value": float((a @ a.T).sum()), "row": a[0],
            "flag": np.bool_(seed % 2 == 0), "count": np.int64(n)}


def failing(k: int) -> dict:
    if k == 2:
        raise ArithmeticError("task 2 fails")
    return {"k": k}


TASKS = [(k, (k, 40)) for k in range(5)]


def test_plain_keeps_types_json_can_hold():
    rec = plain(noisy_sum(1, 3))
    assert isinstance(rec["flag"], bool) and isinstance(rec["count"], int)
    assert isinstance(rec["row"], list) and all(isinstance(x, float) for x in rec["row"])
    assert json.loads(encode_record(rec)) == rec
    with pytest.raises(ValueError):
        encode_record({"x": float("nan")})


def test_every_back_end_gives_the_same_records(tmp_path):
    serial = run_tasks(noisy_sum, TASKS, workers=1)
    pooled = run_tasks(noisy_sum, TASKS, workers=2)
    assert serial == pooled
    assert set(serial) == {k for k, _ in TASKS}
    for k, (seed, n) in TASKS:  # and the same as a direct call, after the JSON round trip
        assert serial[k] == json.loads(encode_record(noisy_sum(seed, n)))


def test_a_rerun_reads_every_entry_and_resumes_a_missing_one(tmp_path):
    store = TaskStore(tmp_path / "c", "test-v1", "k" * 64)
    first = run_tasks(noisy_sum, TASKS, store=store, workers=2)
    stamps = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "c").iterdir()}
    assert sorted(stamps) == [f"task_{k:05d}.json" for k in range(5)]
    store.path(3).unlink()
    calls = []
    again = run_tasks(noisy_sum, TASKS, store=store, prepare=lambda todo: calls.append(todo)
                      or {})
    assert again == first and calls == [[3]]
    for p in (tmp_path / "c").iterdir():
        if p.name != "task_00003.json":
            assert p.stat().st_mtime_ns == stamps[p.name]


@pytest.mark.parametrize("damage, reason", [
    (lambda b: b[: len(b) // 2], "truncated|header|bytes"),
    (lambda b: b[:-3] + bytes([b[-3] ^ 1]) + b[-2:], "SHA-256"),
    (lambda b: b"", "no header"),
    (lambda b: b.replace(b'"format": "test-v1"', b'"format": "test-v0"'), "format"),
])
def test_a_damaged_entry_is_refused_then_recomputed_with_a_warning(tmp_path, damage, reason):
    store = TaskStore(tmp_path, "test-v1", "k" * 64)
    first = run_tasks(noisy_sum, TASKS, store=store)
    good = store.path(1).read_bytes()
    store.path(1).write_bytes(damage(good))
    with pytest.raises(EntryError, match=reason):
        store.read(1)
    with pytest.warns(UserWarning, match="recomputing"):
        again = run_tasks(noisy_sum, TASKS, store=store)
    assert again == first and store.path(1).read_bytes() == good


def test_another_runs_or_tasks_entry_is_refused(tmp_path):
    store = TaskStore(tmp_path, "test-v1", "k" * 64)
    run_tasks(noisy_sum, TASKS[:2], store=store)
    with pytest.raises(EntryError, match="key"):
        TaskStore(tmp_path, "test-v1", "j" * 64).read(0)
    store.path(1).write_bytes(store.path(0).read_bytes())
    with pytest.raises(EntryError, match="id"):
        store.read(1)


def test_a_folder_in_place_of_an_entry_is_moved_aside(tmp_path):
    store = TaskStore(tmp_path, "test-v1", "k" * 64)
    store.path(0).mkdir()
    with pytest.warns(UserWarning, match="recomputing"):
        run_tasks(noisy_sum, TASKS[:1], store=store)
    assert store.read(0)["seed"] == 0
    assert len(list(tmp_path.glob("task_00000.json.broken-*"))) == 1


def test_a_folder_in_place_of_an_entry_is_moved_aside_again_under_the_same_pid(tmp_path):
    """Issue 20: a folder in an entry's place was moved to ``<name>.broken-<pid>``; when that
    name was taken (a process id recurs: in a container, every run has the same one), the
    move failed with "Directory not empty" and every later run stopped there."""
    import os

    store = TaskStore(tmp_path, "test-v1", "k" * 64)
    earlier = tmp_path / f"task_00000.json.broken-{os.getpid()}"
    (earlier / "kept").mkdir(parents=True)
    (store.path(0) / "inside").mkdir(parents=True)
    with pytest.warns(UserWarning, match="recomputing"):
        run_tasks(noisy_sum, TASKS[:1], store=store)
    assert store.read(0)["seed"] == 0
    assert (earlier / "kept").is_dir()  # the earlier copy is left as it was
    assert (tmp_path / f"{earlier.name}-1" / "inside").is_dir()


def test_a_folder_named_like_a_partial_file_does_not_block_the_store(tmp_path):
    """Issue 20: ``open`` unlinked the partial files of dead writers and failed with
    IsADirectoryError on a folder of such a name, before every run."""
    stale = tmp_path / "task_00000.json.partial999999999"
    (stale / "x").mkdir(parents=True)
    store = TaskStore(tmp_path, "test-v1", "k" * 64).open()
    assert not stale.exists() and len(list(tmp_path.glob(f"{stale.name}.broken-*"))) == 1
    assert run_tasks(noisy_sum, TASKS[:1], store=store)[0]["seed"] == 0


def test_scheduler_client_connects_first_and_names_the_option(monkeypatch):
    """The pipelines connect before they write (issue 20): ``scheduler_client`` yields None
    for None and refuses a malformed or unreachable address naming the option."""
    import time

    import reprokit.tasks as tasks

    with tasks.scheduler_client(None) as client:
        assert client is None
    with pytest.raises(ValueError, match="--scheduler must be a Dask address"):
        with tasks.scheduler_client("http://x", "--scheduler"):
            pass
    pytest.importorskip("distributed")
    monkeypatch.setattr(tasks, "CONNECT_TIMEOUT", 1)
    t0 = time.perf_counter()
    with pytest.raises(OSError, match="--scheduler tcp://127.0.0.1:9 is unreachable"):
        with tasks.scheduler_client("tcp://127.0.0.1:9", "--scheduler"):
            raise AssertionError("connected to nothing")
    assert time.perf_counter() - t0 < 15


def test_partial_files_of_dead_writers_are_removed(tmp_path):
    stale = tmp_path / "task_00000.json.partial999999999"
    stale.parent.mkdir(exist_ok=True)
    stale.write_bytes(b"half")
    TaskStore(tmp_path, "test-v1", "k" * 64).open()
    assert not stale.exists()


def test_a_failing_task_raises_its_error_and_keeps_the_finished_ones(tmp_path):
    store = TaskStore(tmp_path, "test-v1", "k" * 64)
    for workers in (1, 2):
        with pytest.raises(ArithmeticError, match="task 2 fails"):
            run_tasks(failing, [(k, (k,)) for k in range(4)], store=store, workers=workers)
    assert store.read(0) == {"k": 0}
    assert not store.path(2).exists()


def test_the_key_follows_settings_versions_and_code():
    base = task_key("f-v1", {"n": 3}, ["flowdata.bie.solver"])
    assert base == task_key("f-v1", {"n": 3}, ["flowdata.bie.solver"])
    assert len({base, task_key("f-v2", {"n": 3}, ["flowdata.bie.solver"]),
                task_key("f-v1", {"n": 4}, ["flowdata.bie.solver"]),
                task_key("f-v1", {"n": 3}, ["flowdata.bie.geometry"]),
                task_key("f-v1", {"n": 3}, ["flowdata.bie.solver"], {"flowdata": "9"})}) == 5


def test_the_cache_stays_quiet_when_intact(tmp_path):
    store = TaskStore(tmp_path, "test-v1", "k" * 64)
    run_tasks(noisy_sum, TASKS, store=store)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        run_tasks(noisy_sum, TASKS, store=store)


def thread_settings(_: int) -> dict:
    """What a worker's BLAS was started with."""
    import os

    from threadpoolctl import threadpool_info

    return {"env": os.environ.get("OPENBLAS_NUM_THREADS"),
            "threads": sorted({i["num_threads"] for i in threadpool_info()
                               if i["user_api"] == "blas"})}


def test_workers_start_with_one_blas_thread_whenever_they_start():
    """The pool starts its processes at the first submit: they must still see the thread
    variables (a worker started with more threads computes other last bits)."""
    out = run_tasks(thread_settings, [(k, (k,)) for k in range(3)], workers=2)
    assert all(r == {"env": "1", "threads": [1]} for r in out.values()), out


_ORPHAN_SCRIPT = """
import os, sys, time
from reprokit.tasks import run_tasks
def main():
    run_tasks(time.sleep, [(k, (60,)) for k in range(2)], workers=2)
if __name__ == "__main__":
    main()
"""


def _children(pid: int) -> list[int]:
    from pathlib import Path

    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def test_workers_end_when_their_parent_is_killed(tmp_path):
    """SIGKILL the parent of a busy pool: its workers end within a few PARENT_POLLs instead
    of running on (they used to outlive it, 0.2-0.5 GB each)."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    if not Path("/proc/self/task").exists():
        pytest.skip("needs Linux /proc")
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root)}
    parent = subprocess.Popen([sys.executable, "-c", _ORPHAN_SCRIPT], env=env, cwd=tmp_path)
    deadline = time.monotonic() + 60
    workers = []
    while time.monotonic() < deadline and len(workers) < 2:
        workers = [c for c in _children(parent.pid) if b"spawn_main" in
                   Path(f"/proc/{c}/cmdline").read_bytes()] if parent.poll() is None else []
        time.sleep(0.2)
    assert len(workers) == 2, "the pool did not start"
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 20
    alive = workers
    while alive and time.monotonic() < deadline:
        time.sleep(0.5)
        alive = [w for w in workers if Path(f"/proc/{w}").exists()
                 and "Z" not in Path(f"/proc/{w}/stat").read_text().split()[2]]
    for w in alive:  # pragma: no cover - clean up after a failure
        os.kill(w, signal.SIGKILL)
    assert alive == [], f"workers {alive} outlived their killed parent"


# --- signals (issue 20, item 3) ---------------------------------------------------------------

_SIGNAL_SCRIPT = """
import sys, time
from reprokit.cli import run_command
from reprokit.tasks import TaskStore, run_tasks


def nap(k, seconds):
    time.sleep(seconds)
    return {"k": k}


def body():
    import __main__  # the workers find nap in this script, imported as __mp_main__
    store = TaskStore(sys.argv[1], "test-v1", "k" * 64)
    run_tasks(__main__.nap, [(k, (k, 0 if k < 2 else 600)) for k in range(4)], store=store,
              workers=3)
    return 0


if __name__ == "__main__":
    sys.exit(run_command(body, "tasks"))
"""


def quick(k: int, seconds: float) -> dict:
    return {"k": k}


@pytest.mark.parametrize("signum, to_group", [
    pytest.param(2, True, id="ctrl-c"), pytest.param(2, False, id="sigint-to-parent"),
    pytest.param(15, False, id="sigterm"), pytest.param(15, True, id="sigterm-to-group")])
def test_a_signal_ends_the_run_and_its_workers_and_keeps_the_finished_tasks(tmp_path, signum,
                                                                            to_group):
    """Two quick tasks and two of 10 minutes on three workers (one of them idle at the end,
    where a Ctrl-C used to give its traceback): once the quick ones are stored,
    Ctrl-C (SIGINT to the whole process group, as a terminal sends it), SIGINT or SIGTERM
    to the parent, or SIGTERM to the group ends the parent and its workers within a few
    seconds (they used to run on, and Ctrl-C printed tracebacks of KeyboardInterrupt,
    BrokenPipeError or "pop from an empty deque"), with one line saying what is kept and
    exit status 128 + the signal; a rerun finds both entries and runs only the other two."""
    from tests import _signals as sig

    if not sig.HAS_PROC:
        pytest.skip("needs Linux /proc")
    script = tmp_path / "run.py"
    script.write_text(_SIGNAL_SCRIPT)
    folder = tmp_path / "c"
    proc = sig.start([script, folder], tmp_path)
    store = TaskStore(folder, "test-v1", "k" * 64)
    sig.wait_until(proc, lambda: store.path(0).exists() and store.path(1).exists()
                   and len(sig.workers(proc.pid)) == 3, 120, "the two quick tasks")
    time.sleep(0.5)
    assert all(sig.ignores(w, 2) for w in sig.workers(proc.pid))  # the parent decides
    rc, seconds, _, err, running = sig.interrupt(proc, signum, to_group)
    assert len(running) == 3
    assert rc == 128 + signum
    name = "Ctrl-C" if signum == 2 else "SIGTERM"
    assert sig.one_line(err, "tasks: ") == (
        f"tasks: interrupted ({name}): 2 of 4 tasks done and kept in {folder}; rerun to "
        "resume")
    assert sorted(p.name for p in folder.iterdir()) == ["task_00000.json", "task_00001.json"]
    todo = []
    again = run_tasks(quick, [(k, (k, 0)) for k in range(4)], store=store,
                      prepare=lambda t: todo.extend(t) or {})
    assert todo == [2, 3] and again == {k: {"k": k} for k in range(4)}


def test_interrupted_says_what_is_kept():
    from reprokit.signals import Interrupted, exit_status, interrupted

    assert str(Interrupted()) == "interrupted (Ctrl-C)"
    exc = interrupted(KeyboardInterrupt(), "3 of 12 designs done and kept in c", True)
    assert str(exc) == "interrupted (Ctrl-C): 3 of 12 designs done and kept in c; rerun to resume"
    assert exit_status(exc) == 130 and exit_status(KeyboardInterrupt()) == 130
    term = interrupted(Interrupted(signum=15), "x")
    assert str(term) == "interrupted (SIGTERM): x" and exit_status(term) == 143
    assert interrupted(term) is term


_CALLBACK_SCRIPT = """
import ctypes, sys, time
from pathlib import Path
from reprokit.cli import run_command

CMP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int))


def slow(a, b):  # Python called back from C, as llvmlite calls numba's compiler
    t = time.perf_counter()
    while time.perf_counter() - t < 0.002:
        pass
    return a[0] - b[0]


def body():
    values = (ctypes.c_int * 300)(*range(300, 0, -1))
    Path(sys.argv[1]).touch()
    ctypes.CDLL(None).qsort(values, 300, 4, CMP(slow))  # a few seconds of callbacks
    Path(sys.argv[2]).touch()
    while True:  # ordinary Python work after the C call
        sum(range(1000))


if __name__ == "__main__":
    sys.exit(run_command(body, "callback"))
"""


def test_a_stop_dropped_inside_a_c_callback_is_raised_again(tmp_path):
    """SIGTERM during C code that calls back into Python: the exception raised in the
    callback is dropped by ctypes (it used to print "Exception ignored on calling ctypes
    callback function" and the work went on: a stop during numba's compiler was lost); now
    it is raised again once the C call returns, quietly, and the command stops."""
    from tests import _signals as sig

    if not sig.HAS_PROC:
        pytest.skip("needs Linux /proc")
    script, sorting, sorted_ = tmp_path / "cb.py", tmp_path / "sorting", tmp_path / "sorted"
    script.write_text(_CALLBACK_SCRIPT)
    proc = sig.start([script, sorting, sorted_], tmp_path)
    try:
        sig.wait_until(proc, sorting.exists, 60, "the C call")
        time.sleep(0.3)
        os.kill(proc.pid, 15)
        out, err = proc.communicate(timeout=120)
    finally:
        sig.kill_group(proc)
    assert sorted_.exists(), "the C call returned"
    assert proc.returncode == 143 and err == "callback: interrupted (SIGTERM)\n", err
