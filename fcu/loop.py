"""The fixed-rate scheduler: simulated time is the authority, wall time only paces it.

Tick k happens at simulated time ``k·dt`` whatever the pacing, so a run's trajectory
does not depend on the speed-up or on the machine's load. Pacing:

* real time × ``speedup``: a deadline scheduler. Tick k is due at wall time
  ``start + k·dt/speedup``; the loop sleeps until :data:`SPIN_S` before the deadline,
  then spins on ``perf_counter``. Every tick's start lateness goes into a fixed-size
  histogram (:class:`LatenessHistogram`: memory does not grow however long the run);
  a tick that starts more than :data:`LATE_S` after its deadline counts as late; when
  the loop falls more than :data:`MAX_BEHIND_TICKS` behind, it drops the backlog
  (re-anchors the schedule) and counts an overrun instead of running a burst of
  catch-up ticks.
* lockstep (``speedup=None``): no sleeping; as fast as the CPU allows.

The loop calls one ``step()`` per tick and stops after ``duration_s`` simulated seconds
or when ``stop`` is set (signal handlers set it).
"""

from __future__ import annotations

import math
import threading
import time
from array import array
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from plant.errors import ConfigError

#: Sleep until this long before a deadline, then spin (s): covers the usual OS sleep jitter
#: (tens of µs here) while leaving the CPU mostly idle (37 % of a core at 1 kHz, measured).
SPIN_S = 0.0003
#: Falling further behind than this many ticks re-anchors the schedule (an overrun).
MAX_BEHIND_TICKS = 50
#: A tick that starts later than this after its deadline counts as late (s).
LATE_S = 0.0005
#: Lockstep reads (and flushes) the ground links every this many ticks
#: (:attr:`LoopConfig.io_every`): 50 ms of simulated time at 1 kHz, about 0.5 ms of wall
#: time at 100x. Each service wakes the ground station's process once per link; at the
#: default rates the telemetry of 50 ticks fits one datagram per link.
LOCKSTEP_IO_EVERY = 50


@dataclass(frozen=True)
class LoopConfig:
    """Loop settings.

    Attributes
    ----------
    rate_hz : float
        Tick rate, Hz (the firmware's loop rate).
    speedup : float or None
        Simulated seconds per wall second; None = lockstep (as fast as possible).
    duration_s : float or None
        Stop after this much simulated time, s; None = until stopped.
    io_every : int
        Service the ground links every this many ticks (1 = every tick): read them, and
        send the telemetry queued since the last time. Telemetry is still built and
        stamped at the tick it is due; only its sending is gathered. Paced runs use 1;
        lockstep runs from ``fcu`` use :data:`LOCKSTEP_IO_EVERY` — at lockstep speed that
        is a fraction of a millisecond of wall time, so replies stay prompt, while the
        syscalls (one ``poll(2)`` per read, one ``sendto`` per datagram) cost a small share
        of the loop instead of a large one every tick. A command then acts at the tick after the read that
        picked it up, and the echoed setpoint still gives its exact simulated time.
    """

    rate_hz: float = 1000.0
    speedup: float | None = 1.0
    duration_s: float | None = None
    io_every: int = 1

    def __post_init__(self) -> None:
        if not (np.isfinite(self.rate_hz) and 1.0 <= self.rate_hz <= 100_000.0):
            raise ConfigError(f"rate must be between 1 and 100000 Hz, got {self.rate_hz!r}")
        if self.speedup is not None and not (np.isfinite(self.speedup) and 0.01 <= self.speedup <= 1e6):
            raise ConfigError(f"speedup must be between 0.01 and 1e6 (or 'max'), got {self.speedup!r}")
        if self.duration_s is not None and not (np.isfinite(self.duration_s) and self.duration_s > 0):
            raise ConfigError(f"duration must be a positive number of seconds, got {self.duration_s!r}")
        every = self.io_every
        if isinstance(every, bool) or not isinstance(every, int) or not 1 <= every <= 1000:
            raise ConfigError(f"io_every must be an integer from 1 to 1000 ticks, got {self.io_every!r}")

    @property
    def dt(self) -> float:
        """Tick period, s."""
        return 1.0 / self.rate_hz


class LatenessHistogram:
    """Tick start lateness, s, as a streaming statistic of fixed size (no per-tick storage).

    Count, sum, minimum and maximum are exact. Percentiles come from a histogram of
    log-spaced buckets, as HdrHistogram and PX4's perf counters keep them: bucket 0 holds
    [0, :data:`LOW_S`), then :data:`PER_OCTAVE` buckets per factor of 2 up to
    ``LOW_S · 2**OCTAVES`` (about 30 h), and a last bucket for everything above. Resolution:
    a percentile is within :data:`RELATIVE_RESOLUTION` (2^(1/64) − 1 ≈ 1.09 %) of
    ``numpy.percentile``'s (its default, linear method) on the same values, plus
    ``LOW_S / 2`` (50 ns) absolute; the 0th and 100th are the exact minimum and maximum.
    Above the top bucket's floor a percentile reads as the maximum. Memory:
    :data:`N_BUCKETS` 64-bit counters (10 KiB), whatever the number of values.

    Values are added in batches (:meth:`add`, vectorised): the loop buffers them in a fixed
    array and adds :data:`BATCH` at a time, which costs less per tick than a list append.
    """

    #: Bottom of the first log-spaced bucket, s; below it values share one bucket.
    LOW_S = 1e-7
    #: Buckets per factor of 2 (bucket width ratio 2^(1/32)).
    PER_OCTAVE = 32
    #: Factors of 2 the log-spaced buckets cover above :data:`LOW_S` (to ~1.1e5 s).
    OCTAVES = 40
    #: Bucket 0, the log-spaced buckets, and the open-ended top one.
    N_BUCKETS = OCTAVES * PER_OCTAVE + 2
    #: Largest relative error of a percentile (each bucket reads as its geometric middle).
    RELATIVE_RESOLUTION = 2.0 ** (1.0 / (2 * PER_OCTAVE)) - 1.0

    __slots__ = ("_counts", "count", "max_s", "min_s", "total_s")

    def __init__(self) -> None:
        self._counts = np.zeros(self.N_BUCKETS, dtype=np.int64)
        #: Values recorded.
        self.count = 0
        #: Their sum, s.
        self.total_s = 0.0
        #: Their minimum and maximum, s (0 while empty).
        self.min_s = 0.0
        self.max_s = 0.0

    def add(self, values_s: object) -> None:
        """Record a batch of lateness values.

        Parameters
        ----------
        values_s : buffer or array_like of float
            Lateness, s; a negative value reads as 0.

        Raises
        ------
        ValueError
            A value is not finite.
        """
        v = np.maximum(np.asarray(values_s, dtype=np.float64), 0.0)
        if v.size == 0:
            return
        lo, hi = float(v.min()), float(v.max())
        if not math.isfinite(hi):  # a NaN or an infinity makes the maximum non-finite
            raise ValueError("lateness values must be finite")
        k = np.floor((np.log2(np.maximum(v, self.LOW_S)) - _LOG2_LOW) * self.PER_OCTAVE).astype(np.intp)
        k += 1
        k[v < self.LOW_S] = 0
        np.minimum(k, self.N_BUCKETS - 1, out=k)
        self._counts += np.bincount(k, minlength=self.N_BUCKETS)
        self.min_s = lo if self.count == 0 else min(self.min_s, lo)
        self.max_s = max(self.max_s, hi)
        self.count += int(v.size)
        self.total_s += float(v.sum())

    @property
    def mean_s(self) -> float:
        """Mean lateness, s (0 while empty)."""
        return self.total_s / self.count if self.count else 0.0

    def percentile_s(self, q: float) -> float:
        """The q-th percentile (0–100) of the values, s (0 while empty), within the class's resolution.

        As ``numpy.percentile``: the value at rank ``(count − 1)·q/100``, interpolated
        linearly between the two neighbouring ranks, each read as its bucket's geometric
        middle clamped to [min, max].
        """
        if not 0.0 <= q <= 100.0:
            raise ValueError(f"percentile must be between 0 and 100, got {q!r}")
        if self.count == 0:
            return 0.0
        rank = (self.count - 1) * q / 100.0
        below = math.floor(rank)
        cumulative = np.cumsum(self._counts)
        a = self._value_at(cumulative, below)
        frac = rank - below
        return a if frac == 0.0 else a + frac * (self._value_at(cumulative, below + 1) - a)

    def _value_at(self, cumulative: np.ndarray, rank: int) -> float:
        """The estimate of the ``rank``-th smallest value (0-based), s: exact at both ends."""
        if rank == 0:
            return self.min_s
        if rank >= self.count - 1:
            return self.max_s
        bucket = int(np.searchsorted(cumulative, rank, side="right"))
        return min(max(float(_MIDDLES_S[bucket]), self.min_s), self.max_s)


def _bucket_middles_s() -> np.ndarray:
    """What each bucket reads as, s: half of ``LOW_S``, the geometric middle of each
    log-spaced bucket, and infinity for the top one (then clamped to the maximum)."""
    h = LatenessHistogram
    logs = (np.arange(h.OCTAVES * h.PER_OCTAVE) + 0.5) / h.PER_OCTAVE
    return np.concatenate(([h.LOW_S / 2], h.LOW_S * 2.0 ** logs, [math.inf]))


_LOG2_LOW = math.log2(LatenessHistogram.LOW_S)
_MIDDLES_S = _bucket_middles_s()
#: Lateness values the loop buffers (a fixed array) before adding them to its histogram:
#: at 1 kHz one batch a second, about 30 µs to add here.
BATCH = 1024


@dataclass
class LoopStats:
    """What the loop measured about itself (fixed size however long the run).

    Attributes
    ----------
    ticks : int
        Ticks run.
    late_ticks : int
        Ticks that started more than :data:`LATE_S` after their deadline (paced runs only).
    overruns : int
        Times the schedule was re-anchored after falling :data:`MAX_BEHIND_TICKS` behind.
    lateness : LatenessHistogram
        Start lateness of every paced tick, s (≥ 0): count, mean, minimum, maximum and
        percentiles (empty in lockstep).
    wall_s : float
        Wall time of the whole run, s.
    """

    ticks: int = 0
    late_ticks: int = 0
    overruns: int = 0
    lateness: LatenessHistogram = field(default_factory=LatenessHistogram)
    wall_s: float = 0.0

    def percentile_ms(self, q: float) -> float:
        """The q-th percentile of tick lateness, ms (0 if nothing was paced), to
        :attr:`LatenessHistogram.RELATIVE_RESOLUTION`; 100 gives the exact maximum."""
        return self.lateness.percentile_s(q) * 1e3


def run_loop(step: Callable[[], object], config: LoopConfig, stop: threading.Event | None = None,
             *, clock: Callable[[], float] = time.perf_counter,
             sleep: Callable[[float], None] = time.sleep, record_lateness: bool = True) -> LoopStats:
    """Run ``step`` once per tick until ``duration_s`` of simulated time or ``stop``.

    ``clock`` (s, monotonic) and ``sleep`` are injectable for tests. Paced ticks' lateness
    is buffered in a fixed array of :data:`BATCH` values and added to
    :attr:`LoopStats.lateness` a batch at a time (the rest on return), so neither the
    statistics nor the loop grow with the run's length.
    """
    stats = LoopStats()
    stop = stop or threading.Event()
    n_ticks = None if config.duration_s is None else round(config.duration_s * config.rate_hz)
    period_wall = None if config.speedup is None else config.dt / config.speedup
    pending = array("d", bytes(8 * BATCH))
    n_pending = 0
    t0 = clock()
    anchor_t, anchor_k = t0, 0
    k = 0
    while not stop.is_set() and (n_ticks is None or k < n_ticks):
        if period_wall is not None:
            due = anchor_t + (k - anchor_k) * period_wall
            now = clock()
            if now < due:
                if due - now > SPIN_S:
                    sleep(due - now - SPIN_S)
                while clock() < due:
                    pass
                now = clock()
            late = now - due  # ≥ 0: the tick starts at or after its deadline
            if late > LATE_S:
                stats.late_ticks += 1
            if record_lateness:
                pending[n_pending] = late
                n_pending += 1
                if n_pending == BATCH:
                    stats.lateness.add(pending)
                    n_pending = 0
            if late > MAX_BEHIND_TICKS * period_wall:
                stats.overruns += 1
                anchor_t, anchor_k = now, k
        step()
        k += 1
        stats.ticks = k
    stats.lateness.add(memoryview(pending)[:n_pending])
    stats.wall_s = clock() - t0
    return stats
