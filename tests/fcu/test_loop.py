"""The fixed-rate scheduler with a fake clock."""

from __future__ import annotations

import pytest

from fcu.loop import MAX_BEHIND_TICKS, LoopConfig, run_loop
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
    assert stats.ticks == 200 and not slept and not stats.lateness_s


@pytest.mark.parametrize("kw", [{"rate_hz": 0.0}, {"speedup": 0.0}, {"duration_s": -1.0},
                                {"rate_hz": float("nan")}])
def test_bad_config_is_refused(kw: dict[str, float]) -> None:
    with pytest.raises(ConfigError):
        LoopConfig(**kw)  # type: ignore[arg-type]
