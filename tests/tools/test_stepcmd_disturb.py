"""``stepcmd --disturb``: a fault and a gust flown over MAVLink against a spawned emulator, graded
as the offline flights of tools.rejection grade them, and the refusals of bad input."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from fcu.faults import FailureType, FailureUnit, Fault
from tools.rejection import FaultHit, Gust, Quantity, RejectionSpec, fly_fault, fly_gust, rejection_metrics

ROOT = Path(__file__).resolve().parents[2]
NONLINEAR = ["--spawn", "--plant", "nonlinear", "--speedup", "max"]


def _run(*args: str, timeout: float = 240.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(ROOT / "tools" / "stepcmd"), *args], capture_output=True,
                          text=True, timeout=timeout, check=False)


def _lines(path: Path) -> dict[str, dict[str, float]]:
    return {line["name"]: line for line in json.loads(path.read_text())["spec"]}


def test_a_motor_cut_over_mavlink_is_graded_as_the_offline_rig_grades_it(tmp_path: Path) -> None:
    out, junit = tmp_path / "cut.json", tmp_path / "cut.xml"
    proc = _run("--disturb", "motor:wrong:1:0.5", "--clear-after", "0.5", "--json", str(out),
                "--junit", str(junit), *NONLINEAR)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-2000:]
    assert "graded from the vehicle log" in proc.stdout and "verdict: PASS" in proc.stdout
    data = json.loads(out.read_text())
    assert data["passed"] and data["source"] == "vehicle log"
    assert 'failures="0"' in junit.read_text()
    # The length the vehicle logged between the fault and its ok (the ground station times the ok).
    found = re.fullmatch(r"motor 1 wrong \(thrust 0.5\) for (\d+\.\d+) s", data["disturbance"])
    assert found, data["disturbance"]
    length = float(found.group(1))
    assert 0.3 < length < 0.8
    rig = fly_fault(FaultHit(Fault(FailureUnit.MOTOR, FailureType.WRONG, 1, 0.5), length))
    band = RejectionSpec.fault().bound(Quantity.PITCH)
    assert band is not None
    expected = rejection_metrics(rig.t_s, rig.deviation(Quantity.PITCH), band.band)
    pitch = _lines(out)["pitch peak < 0.75 rad"]
    # The vehicle took off and held before the fault, the rig starts in exact hover: close, not equal.
    assert pitch["peak"] == pytest.approx(expected.peak, rel=0.02)
    assert pitch["peak_t_s"] == pytest.approx(expected.peak_t_s, abs=0.01)
    recovered = _lines(out)["pitch within ±0.01745 rad by 1.5 s"]
    assert recovered["recovery_s"] == pytest.approx(expected.recovery_s, abs=0.02)


def test_a_gust_over_mavlink_in_hold_is_graded_as_the_offline_flight_grades_it(tmp_path: Path) -> None:
    params, out = tmp_path / "drag.yaml", tmp_path / "gust.json"
    params.write_text("AF_KDV: 0.5\n", encoding="utf-8")
    proc = _run("--disturb", "gust:4:2:1.5", "--json", str(out), *NONLINEAR, "--params", str(params))
    assert proc.returncode == 0, proc.stdout + proc.stderr[-2000:]
    assert "graded from the telemetry" in proc.stdout
    offline = fly_gust(Gust(4.0, 2.0, 1.5), window_s=RejectionSpec.gust().window_s)
    band = RejectionSpec.gust().bound(Quantity.HORIZONTAL)
    assert band is not None
    expected = rejection_metrics(offline.t_s, offline.deviation(Quantity.HORIZONTAL), band.band)
    lines = _lines(out)
    assert lines["horizontal peak < 1 m"]["peak"] == pytest.approx(expected.peak, rel=0.03)
    recovered = lines["horizontal within ±0.1 m by 8 s"]["recovery_s"]
    assert recovered == pytest.approx(expected.recovery_s, abs=0.1)


def test_a_gust_needs_a_drag_and_is_refused_before_arming() -> None:
    proc = _run("--disturb", "gust", *NONLINEAR, timeout=90.0)
    assert proc.returncode == 2
    assert "no drag (AF_KDV 0)" in proc.stderr and "arming" not in proc.stderr


@pytest.mark.parametrize(("args", "why"), [
    (["--disturb", "gust", "--axis", "roll"], "--axis: for a step, not with --disturb"),
    (["--disturb", "motor:wrong:1", "--all", "--csv", "x.csv"], "--all, --csv: for a step"),
    (["--disturb", "motor:wrong:9"], "motors 1..4"),
    (["--disturb", "gust:1:2:-1"], "positive length"),
    (["--disturb", "gust", "--clear-after", "1"], "--clear-after is for a fault"),
    (["--axis", "roll", "--clear-after", "1"], "--clear-after needs a --disturb fault"),
])
def test_bad_disturbances_are_one_line_and_exit_2(args: list[str], why: str) -> None:
    proc = _run(*args, timeout=30.0)
    assert proc.returncode == 2 and why in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
