"""Timing shared by the benchmarks (each run as ``PYTHONPATH=. python benchmarks/<name>.py``)."""

import statistics
import time


def median_time(fn, repeats):
    """``(median wall time [s], last result)`` of ``repeats`` calls of ``fn()``, each timed from its start."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out
