"""Stream rates by simulated time; SET_MESSAGE_INTERVAL semantics."""

from __future__ import annotations

import pytest

from mavlink_bridge.scheduler import OFF, StreamRate, StreamScheduler
from plant.errors import ConfigError

DT = 1e-3


def _count(s: StreamScheduler, seconds: float, msg_id: int, dt: float = DT) -> int:
    return sum(msg_id in s.due(k * dt) for k in range(1, round(seconds / dt) + 1))


def test_default_rates_are_exact_over_simulated_time() -> None:
    s = StreamScheduler([StreamRate(0, 1.0), StreamRate(30, 50.0), StreamRate(32, 30.0)], 1000.0)
    counts = {m: 0 for m in (0, 30, 32)}
    for k in range(1, 10_001):
        for m in s.due(k * DT):
            counts[m] += 1
    assert counts == {0: 10, 30: 500, 32: 300}  # 30 Hz is not a divisor of 1 kHz: due times accumulate


def test_set_interval_default_off_and_clamp() -> None:
    s = StreamScheduler([StreamRate(30, 50.0)], 1000.0)
    assert s.set_interval(30, 4000) == 4000
    assert _count(s, 1.0, 30) == 250
    assert s.set_interval(30, 10) == 1000  # below the loop period: clamped to it
    assert _count(s, 1.0, 30) == 1000
    assert s.set_interval(30, OFF) == OFF and s.interval_us(30) == OFF
    assert _count(s, 1.0, 30) == 0
    assert s.set_interval(30, 0) == 20000 == s.default_interval_us(30)
    assert _count(s, 1.0, 30) == 50
    with pytest.raises(ValueError):
        s.set_interval(30, -5)
    with pytest.raises(KeyError):
        s.set_interval(31, 1000)
    assert 30 in s and 31 not in s


def test_default_faster_than_the_loop_is_clamped() -> None:
    s = StreamScheduler([StreamRate(30, 50.0)], 20.0)
    assert s.interval_us(30) == 50_000
    assert _count(s, 1.0, 30, dt=0.05) == 20
    with pytest.raises(ConfigError):
        StreamScheduler([], 0.0)


def test_a_late_stream_restarts_instead_of_bursting() -> None:
    s = StreamScheduler([StreamRate(30, 100.0)], 1000.0)
    assert s.due(0.0) == [30]
    assert s.due(5.0) == [30]  # five seconds without a publish: one message, not 500
    assert s.due(5.005) == []
    assert s.due(5.010) == [30]
