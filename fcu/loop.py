"""The fixed-rate scheduler: simulated time is the authority, wall time only paces it.

Tick k happens at simulated time ``k·dt`` whatever the pacing, so a run's trajectory
does not depend on the speed-up or on the machine's load. Pacing:

* real time × ``speedup``: a deadline scheduler. Tick k is due at wall time
  ``start + k·dt/speedup``; the loop sleeps until :data:`SPIN_S` before the deadline,
  then spins on ``perf_counter``. A tick that starts after its deadline counts as
  late (its lateness is recorded); when the loop falls more than
  :data:`MAX_BEHIND_TICKS` behind, it drops the backlog (re-anchors the schedule) and
  counts an overrun instead of running a burst of catch-up ticks.
* lockstep (``speedup=None``): no sleeping; as fast as the CPU allows.

The loop calls one ``step()`` per tick and stops after ``duration_s`` simulated seconds
or when ``stop`` is set (signal handlers set it).
"""

from __future__ import annotations

import threading
import time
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


@dataclass
class LoopStats:
    """What the loop measured about itself.

    Attributes
    ----------
    ticks : int
        Ticks run.
    late_ticks : int
        Ticks that started more than :data:`LATE_S` after their deadline (paced runs only).
    overruns : int
        Times the schedule was re-anchored after falling :data:`MAX_BEHIND_TICKS` behind.
    lateness_s : list of float
        Start lateness of every paced tick, s (≥ 0), for percentiles.
    wall_s : float
        Wall time of the whole run, s.
    """

    ticks: int = 0
    late_ticks: int = 0
    overruns: int = 0
    lateness_s: list[float] = field(default_factory=list)
    wall_s: float = 0.0

    def percentile_ms(self, q: float) -> float:
        """The q-th percentile of tick lateness, ms (0 if nothing was paced)."""
        return float(np.percentile(self.lateness_s, q)) * 1e3 if self.lateness_s else 0.0


def run_loop(step: Callable[[], object], config: LoopConfig, stop: threading.Event | None = None,
             *, clock: Callable[[], float] = time.perf_counter,
             sleep: Callable[[float], None] = time.sleep, record_lateness: bool = True) -> LoopStats:
    """Run ``step`` once per tick until ``duration_s`` of simulated time or ``stop``.

    ``clock`` (s, monotonic) and ``sleep`` are injectable for tests.
    """
    stats = LoopStats()
    stop = stop or threading.Event()
    n_ticks = None if config.duration_s is None else round(config.duration_s * config.rate_hz)
    period_wall = None if config.speedup is None else config.dt / config.speedup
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
            late = now - due
            if late > LATE_S:
                stats.late_ticks += 1
            if record_lateness:
                stats.lateness_s.append(max(late, 0.0))
            if late > MAX_BEHIND_TICKS * period_wall:
                stats.overruns += 1
                anchor_t, anchor_k = now, k
        step()
        k += 1
        stats.ticks = k
    stats.wall_s = clock() - t0
    return stats
