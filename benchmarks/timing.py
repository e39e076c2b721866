"""Median time per call.

Single-threaded work is timed with the thread's CPU clock (``time.thread_time``, as the C++
anchor uses CLOCK_THREAD_CPUTIME_ID): on a machine shared with other jobs it leaves out the
time the thread waited for a core, which a wall clock counts. Threaded work (the batch) is
timed with the wall clock, and its CPU time is reported beside it.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def median_seconds(
    fn: Callable[[], object],
    *,
    number: int,
    repeat: int = 7,
    clock: Callable[[], float] = time.thread_time,
) -> float:
    """Median over ``repeat`` runs of the mean time of ``number`` calls [s]."""
    fn()  # warm up (compilation, caches)
    times = []
    for _ in range(repeat):
        t0 = clock()
        for _ in range(number):
            fn()
        times.append((clock() - t0) / number)
    return statistics.median(times)
