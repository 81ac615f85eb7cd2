"""Samples missing from a recording of sample times: the telemetry a ground tool received,
or the ticks of a vehicle's log (``stepcmd``'s step and disturbance windows)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # numpy is imported where used: stepcmd's --help must not load it
    import numpy as np


@dataclass(frozen=True)
class Gaps:
    """Samples missing from a recording.

    Attributes
    ----------
    period_s : float
        The recording's sample period (the median spacing), s.
    received : int
        Samples received.
    missing : int
        Samples the gaps would have held.
    gaps : tuple of (float, float)
        Each gap as (time of the sample before it, time of the sample after it), s;
        at the ends of a span, its start or end instead.
    """

    period_s: float
    received: int
    missing: int
    gaps: tuple[tuple[float, float], ...]

    @property
    def longest_s(self) -> float:
        """The longest gap, s (0 if none)."""
        return max((b - a for a, b in self.gaps), default=0.0)

    def describe(self) -> str:
        """One line: how many samples are missing, and the longest gap."""
        if not self.missing:
            return f"{self.received} samples, none missing"
        a, b = max(self.gaps, key=lambda g: g[1] - g[0])
        return (f"{self.missing} of {self.received + self.missing} samples missing in {len(self.gaps)} gaps "
                f"(longest {1000 * (b - a):.0f} ms after t = {a:.3f} s)")

    def to_json(self) -> dict[str, Any]:
        """The counts (gaps as ``[t_before, t_after]`` pairs, s)."""
        return {"period_s": self.period_s, "received": self.received, "missing": self.missing,
                "gaps": [list(g) for g in self.gaps]}


def find_gaps(t_s: Sequence[float] | np.ndarray, period_s: float | None = None,
              span: tuple[float, float] | None = None) -> Gaps:
    """The gaps in a sorted series of sample times (s): spacings over 1.5 periods.

    ``period_s`` defaults to the median spacing. A gap of spacing ``d`` is missing
    ``round(d / period) − 1`` samples. With ``span`` (start, end, s), the samples due
    between the start and the first sample, and between the last sample and the end,
    are missing too.

    Examples
    --------
    >>> g = find_gaps([0.0, 0.004, 0.008, 0.02, 0.024])
    >>> g.missing, g.gaps
    (2, ((0.008, 0.02),))
    >>> find_gaps([0.008, 0.012], 0.004, span=(0.0, 0.02)).missing  # 0, 0.004, 0.016, 0.02
    4
    """
    import numpy as np

    t = np.asarray(t_s, dtype=float)
    period = period_s if period_s is not None else (float(np.median(np.diff(t))) if t.size >= 2 else math.nan)
    if not period > 0.0:
        return Gaps(period, int(t.size), 0, ())
    gaps: list[tuple[float, float]] = []
    missing = 0
    if span is not None:
        if t.size == 0:
            n = math.floor((span[1] - span[0]) / period + 1e-6) + 1
            return Gaps(period, 0, n, ((span[0], span[1]),))
        head = math.floor((float(t[0]) - span[0]) / period + 1e-6)
        if head > 0:
            missing += head
            gaps.append((span[0], float(t[0])))
    d = np.diff(t)
    for k in np.flatnonzero(d > 1.5 * period):
        missing += round(float(d[k]) / period) - 1
        gaps.append((float(t[k]), float(t[k + 1])))
    if span is not None:
        tail = math.floor((span[1] - float(t[-1])) / period + 1e-6)
        if tail > 0:
            missing += tail
            gaps.append((float(t[-1]), span[1]))
    return Gaps(period, int(t.size), missing, tuple(gaps))
