"""Which telemetry streams are due, by simulated time.

Each stream has an interval in integer microseconds of simulated time; a stream is due
at its first :meth:`StreamScheduler.due` call and then every interval after that
(due times accumulate, so the long-run rate is exact even when the interval is not a
multiple of the loop period; after falling more than one interval behind, the
schedule restarts from now rather than bursting). Intervals follow MAVLink's
SET_MESSAGE_INTERVAL: ``0`` restores the default, ``-1`` turns the stream off, and a
positive interval below the loop period is clamped to the loop period (the loop
cannot send faster than it ticks).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from plant.errors import ConfigError

#: MESSAGE_INTERVAL / SET_MESSAGE_INTERVAL value for "stream off".
OFF = -1


@dataclass(frozen=True)
class StreamRate:
    """A stream's identity and default rate.

    Attributes
    ----------
    msg_id : int
        MAVLink message id.
    default_rate_hz : float
        Rate before any SET_MESSAGE_INTERVAL, Hz (> 0).
    """

    msg_id: int
    default_rate_hz: float


class StreamScheduler:
    """Per-stream intervals and due times (see the module docstring).

    Parameters
    ----------
    streams : iterable of StreamRate
        The streams, in sending order.
    loop_rate_hz : float
        The loop's tick rate, Hz: no stream runs faster.
    """

    def __init__(self, streams: Iterable[StreamRate], loop_rate_hz: float) -> None:
        if not (math.isfinite(loop_rate_hz) and loop_rate_hz > 0):
            raise ConfigError(f"loop rate must be positive, got {loop_rate_hz!r}")
        self.loop_period_us = max(1, round(1e6 / loop_rate_hz))
        self._default: dict[int, int] = {}
        for s in streams:
            self._default[s.msg_id] = self._clamp(round(1e6 / s.default_rate_hz))
        self._interval: dict[int, int] = dict(self._default)
        self._next: dict[int, int | None] = dict.fromkeys(self._default)
        self._earliest: float = -math.inf  # no stream is due before this (µs): the per-tick fast path

    def _clamp(self, interval_us: int) -> int:
        return max(interval_us, self.loop_period_us)

    def __contains__(self, msg_id: object) -> bool:
        return msg_id in self._default

    def interval_us(self, msg_id: int) -> int:
        """The interval in force, µs (:data:`OFF` if off); KeyError if not a stream."""
        return self._interval[msg_id]

    def default_interval_us(self, msg_id: int) -> int:
        """The default interval (clamped to the loop period), µs."""
        return self._default[msg_id]

    def set_interval(self, msg_id: int, interval_us: int) -> int:
        """Apply a SET_MESSAGE_INTERVAL; returns the interval now in force, µs.

        Parameters
        ----------
        msg_id : int
            A stream id (KeyError otherwise).
        interval_us : int
            ``0`` default, ``-1`` off, ``> 0`` the interval (clamped to the loop period).
            Other negative values raise ValueError.
        """
        if msg_id not in self._default:
            raise KeyError(msg_id)
        if interval_us == 0:
            new = self._default[msg_id]
        elif interval_us == OFF:
            new = OFF
        elif interval_us > 0:
            new = self._clamp(interval_us)
        else:
            raise ValueError(f"interval {interval_us} us: expected -1, 0 or > 0")
        if new != self._interval[msg_id]:
            self._interval[msg_id] = new
            self._next[msg_id] = None  # due at the next call, then every interval
            self._earliest = -math.inf
        return new

    @property
    def next_due_us(self) -> float:
        """No stream is due before this simulated time, µs (−inf: unknown until the next :meth:`due`)."""
        return self._earliest

    def due(self, now_s: float) -> list[int]:
        """The streams due at simulated time ``now_s``, in stream order; advances their schedule."""
        now = round(now_s * 1e6)
        if now < self._earliest:
            return []
        out: list[int] = []
        earliest = math.inf
        for msg_id, interval in self._interval.items():
            if interval == OFF:
                continue
            nxt = self._next[msg_id]
            if nxt is None or now >= nxt:
                out.append(msg_id)
                nxt = now + interval if nxt is None else nxt + interval
                if nxt <= now:  # more than one interval behind: restart from now
                    nxt = now + interval
                self._next[msg_id] = nxt
            earliest = min(earliest, nxt)
        self._earliest = earliest
        return out
