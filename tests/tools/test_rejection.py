"""Disturbance-rejection grading (tools.rejection): the metrics, the spec file, a graded gust."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from plant.errors import ConfigError
from tools import rejection
from tools.rejection import AxisBound, RejectionSpec, fly_gust, load_rejection_spec, rejection_metrics


def test_metrics_peak_and_recovery() -> None:
    t = np.arange(6.0)
    r = rejection_metrics(t, [0.0, 0.3, 0.6, 0.2, 0.05, 0.0], 0.1)
    assert (r.peak_m, r.peak_t_s, r.recovery_s) == (0.6, 2.0, 4.0)
    assert rejection_metrics(t, [0.0] * 6, 0.1).recovery_s == 0.0  # never left the band
    assert math.isnan(rejection_metrics(t, [0.0, 0.3, 0.0, 0.0, 0.0, 0.2], 0.1).recovery_s)
    with pytest.raises(ConfigError, match="as many times"):
        rejection_metrics(t, [0.0], 0.1)


def test_spec_file(tmp_path: Path) -> None:
    path = tmp_path / "spec.yaml"
    path.write_text("window_s: 10\nhorizontal: {peak_max_m: 2, band_m: 0.2, recovery_max_s: 6}\n"
                    "vertical: {peak_max_m: 0.5, band_m: 0.1, recovery_max_s: 6}\n", encoding="utf-8")
    expected = RejectionSpec(10.0, AxisBound(2.0, 0.2, 6.0), AxisBound(0.5, 0.1, 6.0))
    assert load_rejection_spec(path) == expected
    path.write_text("window_s: 10\nhorizontal: {peak_max_m: 2, band_m: 0.2, recovery_max: 6}\n",
                    encoding="utf-8")
    with pytest.raises(ConfigError, match=r"horizontal: unknown key\(s\) recovery_max"):
        load_rejection_spec(path)


def test_a_gust_moves_the_held_vehicle_downwind_and_hold_brings_it_back() -> None:
    spec = RejectionSpec.default()
    a = fly_gust(spec=spec)
    b = fly_gust(spec=spec)
    assert np.array_equal(a.horizontal_m, b.horizontal_m)  # the same flight, bit for bit
    assert 0.3 < a.horizontal.peak_m < spec.horizontal.peak_max_m
    assert 1.0 < a.horizontal.peak_t_s < 3.0  # after the gust's peak at 1 s
    assert a.horizontal.recovery_s < spec.horizontal.recovery_max_s
    assert a.vertical.peak_m < 0.01
    # Without drag the gust has nothing to push: no deviation at all.
    still = fly_gust(kdv=0.0, spec=spec)
    assert still.horizontal.peak_m == 0.0


def test_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert rejection.main([]) == 0
    out = capsys.readouterr().out
    assert out.count("PASS") == 4 and "horizontal peak < 1 m" in out
    tight = tmp_path / "tight.yaml"
    tight.write_text("window_s: 15\nhorizontal: {peak_max_m: 0.1, band_m: 0.1, recovery_max_s: 8}\n"
                     "vertical: {peak_max_m: 0.1, band_m: 0.05, recovery_max_s: 8}\n", encoding="utf-8")
    assert rejection.main(["--spec", str(tight)]) == 1
    assert "FAIL  horizontal peak < 0.1 m" in capsys.readouterr().out
    assert rejection.main(["--law", "nope"]) == 2
    assert rejection.main(["--gust-dur", "0"]) == 2
    assert rejection.main(["--spec", str(tmp_path / "missing.yaml")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3 and all(line.startswith("python -m tools.rejection: error: ") for line in err)
