"""Disturbance-rejection grading (tools.rejection): the metrics, the spec file, the disturbances,
a graded gust in HOLD and a graded fault in the hover hold on the offline rig."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fcu.faults import FailureType, FailureUnit, Fault
from plant.errors import ConfigError
from tools import rejection
from tools.rejection import (
    Bound,
    FaultHit,
    Gust,
    Quantity,
    RejectionSpec,
    fly_fault,
    fly_gust,
    grade_deviations,
    load_rejection_spec,
    parse_disturbance,
    rejection_metrics,
)


def test_metrics_peak_and_recovery() -> None:
    t = np.arange(6.0)
    r = rejection_metrics(t, [0.0, 0.3, 0.6, 0.2, 0.05, 0.0], 0.1)
    assert (r.peak, r.peak_t_s, r.recovery_s) == (0.6, 2.0, 4.0)
    assert rejection_metrics(t, [0.0] * 6, 0.1).recovery_s == 0.0  # never left the band
    assert math.isnan(rejection_metrics(t, [0.0, 0.3, 0.0, 0.0, 0.0, 0.2], 0.1).recovery_s)
    with pytest.raises(ConfigError, match="as many times"):
        rejection_metrics(t, [0.0], 0.1)
    with pytest.raises(ConfigError, match="not finite"):
        rejection_metrics(t, [0.0, math.nan, 0.0, 0.0, 0.0, 0.0], 0.1)


def test_spec_file(tmp_path: Path) -> None:
    path = tmp_path / "spec.yaml"
    path.write_text("window_s: 10\nhorizontal: {peak_max: 2, band: 0.2, recovery_max_s: 6}\n"
                    "vertical: {peak_max: 0.5, band: 0.1, recovery_max_s: 6}\n", encoding="utf-8")
    expected = RejectionSpec(10.0, ((Quantity.HORIZONTAL, Bound(2.0, 0.2, 6.0)),
                                    (Quantity.VERTICAL, Bound(0.5, 0.1, 6.0))))
    assert load_rejection_spec(path) == expected
    path.write_text("window_s: 10\nhorizontal: {peak_max: 2, band: 0.2, recovery_max: 6}\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"horizontal: unknown key\(s\) recovery_max"):
        load_rejection_spec(path)
    path.write_text("window_s: 10\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="no deviation bounded"):
        load_rejection_spec(path)
    path.write_text("window_s: 10\nroll: {peak_max: -1, band: 0.2, recovery_max_s: 6}\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="peak_max"):
        load_rejection_spec(path)


def test_disturbances_parse_with_one_line_errors() -> None:
    assert parse_disturbance("gust") == Gust()
    assert parse_disturbance("GUST:3:-1:4") == Gust(3.0, -1.0, 4.0)
    hit = parse_disturbance("motor:wrong:2:0.6", 0.25)
    assert hit == FaultHit(Fault(FailureUnit.MOTOR, FailureType.WRONG, 2, 0.6), 0.25)
    assert [(s.t_s, s.fault.type) for s in hit.scenario(2.0)] == [(2.0, FailureType.WRONG),
                                                                  (2.25, FailureType.OK)]
    held = parse_disturbance("gyro:stuck")
    assert isinstance(held, FaultHit) and len(held.scenario(1.0)) == 1  # held: no ok
    for bad, why in (("gust:1:2:0", "positive length"), ("gust:x", "numbers"), ("motor", "expected"),
                     ("motor:wrong:9", "motors 1..4"), ("motor:wrong:1:1.5", "fraction"),
                     ("baro:bogus", "unknown type"), ("motor:wrong:a", "integer")):
        with pytest.raises(ConfigError, match=why):
            parse_disturbance(bad)
    with pytest.raises(ConfigError, match="--clear-after"):
        parse_disturbance("gust", 1.0)
    with pytest.raises(ConfigError, match="--clear-after"):
        parse_disturbance("motor:off:1", 0.0)


def test_a_gust_moves_the_held_vehicle_downwind_and_hold_brings_it_back() -> None:
    spec = RejectionSpec.gust()
    a = fly_gust(window_s=spec.window_s)
    b = fly_gust(window_s=spec.window_s)
    assert np.array_equal(a.deviation(Quantity.HORIZONTAL), b.deviation(Quantity.HORIZONTAL))  # bit for bit
    lines = {name.split()[0] + (" peak" if "peak" in name else " band"): r
             for name, _, _, r in grade_deviations(a, spec)}
    h = lines["horizontal peak"]
    assert 0.3 < h.peak < 1.0
    assert 1.0 < h.peak_t_s < 3.0  # after the gust's peak at 1 s
    assert h.recovery_s < 8.0
    assert lines["vertical peak"].peak < 0.01
    assert all(ok for _, ok, _, _ in grade_deviations(a, spec))
    # Without drag the gust has nothing to push: no deviation at all.
    still = fly_gust(kdv=0.0, window_s=spec.window_s)
    assert still.deviation(Quantity.HORIZONTAL).max() == 0.0


def test_a_motor_cut_shows_on_pitch_and_is_rejected_a_persisting_loss_is_not() -> None:
    spec = RejectionSpec.fault()
    cut = FaultHit(Fault(FailureUnit.MOTOR, FailureType.WRONG, 1, 0.5), 0.5)
    a = fly_fault(cut)
    assert np.array_equal(a.deviation(Quantity.PITCH), fly_fault(cut).deviation(Quantity.PITCH))
    graded = grade_deviations(a, spec)
    assert all(ok for _, ok, _, _ in graded), graded
    pitch = rejection_metrics(a.t_s, a.deviation(Quantity.PITCH), math.radians(1.0))
    assert 0.1 < pitch.peak < 0.75 and 0.0 < pitch.peak_t_s < 0.5  # motor 1 is on the pitch arm
    assert 0.5 < pitch.recovery_s < 1.5  # after the thrust comes back at 0.5 s
    assert a.deviation(Quantity.ROLL).max() < pitch.peak / 10
    # Held, the loss leaves a steady pitch error: the shipped laws have no integral action there.
    held = grade_deviations(fly_fault(FaultHit(cut.fault)), spec)
    assert [name for name, ok, _, _ in held if not ok] == ["pitch within ±0.01745 rad by 1.5 s"]


def test_a_spec_must_bound_what_the_flight_measures() -> None:
    hit = parse_disturbance("gyro:wrong", 0.5)
    assert isinstance(hit, FaultHit)
    run = fly_fault(hit, window_s=1.0)
    with pytest.raises(ConfigError, match="bounds horizontal, vertical, which this flight does not measure"):
        grade_deviations(run, RejectionSpec.gust())


def test_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert rejection.main([]) == 0
    out = capsys.readouterr().out
    assert out.count("PASS") == 4 and "horizontal peak < 1 m" in out
    assert rejection.main(["--disturb", "motor:wrong:1:0.5", "--clear-after", "0.5", "--law", "pd"]) == 0
    out = capsys.readouterr().out
    assert out.count("PASS") == 8 and "hover hold on the offline rig" in out
    tight = tmp_path / "tight.yaml"
    tight.write_text("window_s: 15\nhorizontal: {peak_max: 0.1, band: 0.1, recovery_max_s: 8}\n",
                     encoding="utf-8")
    assert rejection.main(["--spec", str(tight)]) == 1
    assert "FAIL  horizontal peak < 0.1 m" in capsys.readouterr().out
    assert rejection.main(["--law", "nope"]) == 2
    assert rejection.main(["--disturb", "gust:1:0:0"]) == 2
    assert rejection.main(["--spec", str(tmp_path / "missing.yaml")]) == 2
    assert rejection.main(["--disturb", "motor:off:1", "--spec", str(tight)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 4 and all(line.startswith("python -m tools.rejection: error: ") for line in err)
