"""What the speed benchmarks share: one core and one thread per process, and the best of a few timings.

from measure import one_core, seconds_per_call

one_core()  # before NumPy, numba or torch are imported: they read their thread counts then
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable

THREAD_VARIABLES = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""The variables that set the numeric libraries' thread counts."""


def one_core() -> None:
    """Pin this process to one CPU (where the OS lets it: Linux) and its numeric libraries to one thread."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    for name in THREAD_VARIABLES:
        os.environ[name] = "1"


def seconds_per_call(fn: Callable[[], object], seconds: float, rounds: int = 3) -> float:
    """Seconds per call of ``fn``: the best of ``rounds`` timings, each calling it for ``seconds / rounds``.

    Example:
        >>> 0 < seconds_per_call(lambda: sum(range(100)), seconds=0.03) < 1e-3
        True
    """
    best = float("inf")
    for _ in range(rounds):
        calls, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds / rounds:
            for _ in range(50):
                fn()
            calls += 50
        best = min(best, (time.perf_counter() - start) / calls)
    return best


def machine() -> dict[str, object]:
    """The CPU and its core count, and the load average over the last minute, as a record names them.

    Example:
        >>> sorted(machine())
        ['load_average', 'machine']
    """
    cpu = platform.processor() or platform.machine()
    return {"machine": f"{cpu}, {os.cpu_count()} cores", "load_average": os.getloadavg()[0]}
