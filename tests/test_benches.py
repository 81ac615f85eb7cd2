"""The disturbance benchmarks run and print every case against their baseline (no timing asserted)."""

from __future__ import annotations

import pytest

from bench import bench_sensors, bench_wind


@pytest.mark.parametrize("bench", [bench_wind, bench_sensors], ids=["wind", "sensors"])
def test_the_bench_prints_every_case_against_its_baseline(bench: object,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    assert bench.main(["--seconds", "0.02", "--repeats", "1"]) == 0  # type: ignore[attr-defined]
    out = capsys.readouterr().out
    base = next(iter(bench.CASES))  # type: ignore[attr-defined]
    for name in bench.CASES:  # type: ignore[attr-defined]
        assert f"  {name} " in out and f"x {base})" in out, out
