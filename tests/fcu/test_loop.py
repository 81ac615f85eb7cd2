"""The fixed-rate scheduler with a fake clock, and its bounded lateness statistics."""

from __future__ import annotations

import functools
import gc
import itertools
import math
import sys
import tracemalloc
from collections.abc import Callable

import numpy as np
import pytest

from fcu.loop import BATCH, MAX_BEHIND_TICKS, LatenessHistogram, LoopConfig, LoopStats, run_loop
from plant.errors import ConfigError


class FakeClock:
    """A wall clock that advances when slept on, when work is simulated, and by 1 µs per
    read (so the scheduler's final spin on the clock terminates, as on a real clock)."""

    def __init__(self) -> None:
        self.t = 100.0

    def now(self) -> float:
        self.t += 1e-6
        return self.t

    def sleep(self, s: float) -> None:
        self.t += s


def test_paced_loop_keeps_the_schedule_without_drift() -> None:
    clock = FakeClock()
    ticks: list[float] = []
    stats = run_loop(lambda: ticks.append(clock.now()), LoopConfig(rate_hz=1000.0, duration_s=0.5),
                     clock=clock.now, sleep=clock.sleep)
    assert stats.ticks == 500 and stats.late_ticks == 0 and stats.overruns == 0
    # Tick k starts at its deadline start + k·dt: no accumulated drift.
    assert ticks[-1] - ticks[0] == pytest.approx(0.499, abs=2e-5)


def test_speedup_scales_the_wall_period() -> None:
    clock = FakeClock()
    ticks: list[float] = []
    run_loop(lambda: ticks.append(clock.now()), LoopConfig(rate_hz=100.0, speedup=4.0, duration_s=1.0),
             clock=clock.now, sleep=clock.sleep)
    assert len(ticks) == 100 and ticks[-1] - ticks[0] == pytest.approx(99 * 0.01 / 4, abs=2e-5)


def test_a_slow_tick_is_late_and_a_long_stall_re_anchors() -> None:
    clock = FakeClock()
    k = 0

    def step() -> None:
        nonlocal k
        k += 1
        if k == 10:
            clock.t += 0.003  # 3 ticks' worth of work: the next ticks catch up
        if k == 100:
            clock.t += (MAX_BEHIND_TICKS + 10) * 0.001  # a stall: drop the backlog
    stats = run_loop(step, LoopConfig(rate_hz=1000.0, duration_s=0.3), clock=clock.now, sleep=clock.sleep)
    assert stats.ticks == 300
    assert stats.late_ticks >= 3 and stats.overruns == 1
    assert stats.percentile_ms(100) >= 3.0


def test_lockstep_never_sleeps() -> None:
    slept: list[float] = []
    stats = run_loop(lambda: None, LoopConfig(speedup=None, duration_s=0.2), sleep=slept.append)
    assert stats.ticks == 200 and not slept and stats.lateness.count == 0


@pytest.mark.parametrize("kw", [{"rate_hz": 0.0}, {"speedup": 0.0}, {"duration_s": -1.0},
                                {"rate_hz": float("nan")}])
def test_bad_config_is_refused(kw: dict[str, float]) -> None:
    with pytest.raises(ConfigError):
        LoopConfig(**kw)  # type: ignore[arg-type]


def _fast_clock(step_s: float = 0.0004) -> Callable[[], float]:
    """A wall clock read in C that advances ``step_s`` per read: a paced run of a million
    ticks in well under a second, a share of them late (the read after a sleep lands past
    the deadline)."""
    return functools.partial(next, itertools.count(100.0, step_s))


def _paced(n_ticks: int) -> LoopStats:
    return run_loop(lambda: None, LoopConfig(rate_hz=1000.0, duration_s=n_ticks / 1000.0),
                    clock=_fast_clock(), sleep=lambda s: None)


def _deep_size(obj: object) -> int:
    """Bytes held by ``obj`` and everything it refers to (types and modules aside)."""
    seen: set[int] = set()
    todo = [obj]
    total = 0
    while todo:
        o = todo.pop()
        if id(o) in seen or isinstance(o, type) or type(o).__name__ == "module":
            continue
        seen.add(id(o))
        total += sys.getsizeof(o)  # a numpy array counts its own data buffer
        todo.extend(gc.get_referents(o))
    return total


def test_the_statistics_have_the_same_size_after_a_thousand_and_a_million_ticks() -> None:
    short, long = _paced(1_000), _paced(1_000_000)
    assert (short.ticks, long.ticks) == (1_000, 1_000_000)
    assert (short.lateness.count, long.lateness.count) == (1_000, 1_000_000)  # every tick recorded
    assert long.late_ticks > 0
    assert _deep_size(long) == _deep_size(short) < 16_000


def test_a_paced_run_does_not_grow_while_it_runs() -> None:
    # A per-tick list would hold 32 bytes a tick: 1.2 MB more for the longer run.
    def peak_bytes(n_ticks: int) -> int:
        tracemalloc.start()
        try:
            before = tracemalloc.get_traced_memory()[0]
            _paced(n_ticks)
            return tracemalloc.get_traced_memory()[1] - before
        finally:
            tracemalloc.stop()
    assert abs(peak_bytes(40 * BATCH) - peak_bytes(2 * BATCH)) < 1_000


def test_every_paced_tick_is_recorded_including_a_last_partial_batch() -> None:
    stats = _paced(2 * BATCH + 7)
    assert stats.lateness.count == stats.ticks == 2 * BATCH + 7
    assert stats.percentile_ms(100) == stats.lateness.max_s * 1e3 > 0.0


def test_lateness_percentiles_agree_with_numpy_within_the_stated_resolution() -> None:
    # Given lateness as a loaded host gives it: exact zeros, sub-resolution values, a
    # log-normal body around 5 µs, late ticks of milliseconds and two stalls.
    rng = np.random.default_rng(7)
    sample = np.concatenate([np.zeros(50), rng.uniform(0.0, 1e-7, 200),
                             rng.lognormal(np.log(5e-6), 1.0, 50_000), rng.uniform(5e-4, 5e-3, 300),
                             [0.2, 3.0]])
    rng.shuffle(sample)
    hist = LatenessHistogram()
    # When recorded a batch at a time, as the loop does (the last batch partial),
    for start in range(0, sample.size, BATCH):
        hist.add(sample[start:start + BATCH])
    # then count, mean and both ends are exact and every percentile within the resolution.
    assert hist.count == sample.size and hist.mean_s == pytest.approx(sample.mean(), rel=1e-12)
    assert (hist.min_s, hist.max_s) == (sample.min(), sample.max())
    assert LatenessHistogram.RELATIVE_RESOLUTION == pytest.approx(0.0109, abs=1e-4)
    for q in (0, 0.1, 1, 5, 25, 50, 75, 90, 99, 99.5, 99.9, 99.99, 100):
        ref = float(np.percentile(sample, q))
        bound = LatenessHistogram.RELATIVE_RESOLUTION * ref + LatenessHistogram.LOW_S / 2
        assert abs(hist.percentile_s(q) - ref) <= bound, q
    assert hist.percentile_s(0) == 0.0 and hist.percentile_s(100) == 3.0


def test_an_empty_histogram_reads_zero_and_bad_input_is_refused() -> None:
    hist = LatenessHistogram()
    hist.add([])
    assert hist.count == 0 and hist.percentile_s(99) == hist.mean_s == 0.0
    with pytest.raises(ValueError, match="finite"):
        hist.add([1e-3, math.nan])
    with pytest.raises(ValueError, match="between 0 and 100"):
        hist.percentile_s(101)
    hist.add([-1e-6])  # before the deadline: on time
    assert hist.max_s == 0.0 and hist.count == 1
