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


def test_the_rig_bench_prints_both_plants_every_law_and_the_lockstep_figures(
        capsys: pytest.CaptureFixture[str]) -> None:
    from bench import bench_rig
    from fcu.laws import Law

    assert bench_rig.main(["--seconds", "0.01", "--repeats", "1", "--lockstep-s", "0.02",
                           "--lockstep-repeats", "1", "--no-send-process"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("plant step (plant.quadstep): "), out
    nonlinear = next(line for line in out.splitlines() if line.startswith("rig nonlinear: "))
    assert "target >= 100x on every law: " in nonlinear and nonlinear.endswith(("PASS)", "FAIL)")), out
    assert "\nrig paper: " in out and "\nlockstep paper: " in out and "\nlockstep nonlinear: " in out, out
    for law in Law:
        assert f"  {law.label} " in out, out


def test_the_campaign_bench_compares_serial_one_and_two_workers_and_the_ceiling(
        capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("distributed")
    from bench import bench_campaign

    assert bench_campaign.main(["--flights", "24", "--sample-draws", "1",
                                "--rounds", "1"]) == 0  # 0: every flight identical to the serial one
    out = capsys.readouterr().out
    for part in ("serial, in process: 24 flights", "identical to serial: True", "speed-up 1 -> 2 workers: ",
                 "the machine's own ceiling", "whole campaign on 2 local workers: 24 flights",
                 "prediction: 32"):
        assert part in out, out
