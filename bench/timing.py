"""Timing helper shared by the benchmarks: one round of a measured loop, gc off."""

from __future__ import annotations

import gc
import time
from collections.abc import Callable


def per_item_us(run: Callable[[], int]) -> float:
    """µs per item of one round; ``run`` does the work and returns how many items
    (calls, messages) it handled. The garbage collector is off during the round, as
    :mod:`timeit` does, so a collection does not land in one round only."""
    gc.disable()
    try:
        t0 = time.perf_counter_ns()
        n = run()
        return (time.perf_counter_ns() - t0) / n / 1e3
    finally:
        gc.enable()
