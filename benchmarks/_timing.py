"""The timer of the benchmarks: the best wall time of repeated calls."""

import time


def best_of(fn, repeats: int = 3, warmup: bool = True) -> float:
    """Smallest wall time, s, of ``repeats`` calls of ``fn`` (after one warm-up call unless
    ``warmup`` is False): the least disturbed run on a shared machine."""
    if warmup:
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)
