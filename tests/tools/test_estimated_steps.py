"""The shipped nonlinear set flown on the estimate (SIM_ESTIMATOR 1) against the paper's spec:
what docs/disturbances.md says of it ("0 of 24 pass; every failure is of a band 1 % of the step
wide; on the rig the z steps also overshoot"), offline for the 24 steps and over MAVLink for one."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from fcu.estimator import NavigationSettings
from fcu.gains import default_gain_set
from fcu.laws import Law
from plant.airframe import load_airframe
from plant.axes import AXES
from tools import flights
from tools.grading import StepSpec, check_spec, step_metrics

ROOT = Path(__file__).resolve().parents[2]
#: The spec lines whose band is 1 % of the step wide (precision, and the envelope's bounds).
ONE_PERCENT_BANDS = {"precision ±1%", "upper envelope", "lower envelope"}
STEPCMD_AMPLITUDE = {"roll": math.radians(10.0), "pitch": math.radians(10.0), "yaw": math.radians(10.0),
                     "z": 1.0}


def _failed(axis: str, law: Law, navigation: NavigationSettings | None) -> set[str]:
    spec = StepSpec.paper()
    r = flights.fly_set(default_gain_set("nonlinear"), law, axis, load_airframe(), dt=1e-3,
                        amplitude=STEPCMD_AMPLITUDE[axis], navigation=navigation, seed=1)
    m = step_metrics(r.t_s, r.y, reference=r.reference, t_step=0.0)
    return {c.name for c in check_spec(r.t_s, r.y, m, spec) if not c.passed}


@pytest.mark.parametrize("axis", AXES)
def test_on_the_estimate_every_step_fails_only_the_narrow_bands(axis: str) -> None:
    for law in Law:
        failed = _failed(axis, law, NavigationSettings())
        assert failed, f"{law.label} {axis} passes on the estimate: update docs/disturbances.md"
        allowed = ONE_PERCENT_BANDS | ({"overshoot < 10%"} if axis == "z" else set())
        assert failed <= allowed, (law.label, axis, failed)
        assert not _failed(axis, law, None)  # on the exact state the same step passes


def test_over_mavlink_a_roll_step_on_the_estimate_fails_only_the_narrow_bands(tmp_path: Path) -> None:
    params, out = tmp_path / "estimator.yaml", tmp_path / "step.json"
    params.write_text("SIM_ESTIMATOR: 1\n", encoding="utf-8")
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "stepcmd"), "--axis", "roll", "--law",
                           "pd2lqr", "--json", str(out), "--spawn", "--plant", "nonlinear", "--gains",
                           "nonlinear", "--speedup", "max", "--params", str(params)],
                          capture_output=True, text=True, timeout=240, check=False)
    assert proc.returncode == 1, proc.stdout + proc.stderr[-2000:]
    data = json.loads(out.read_text())
    failed = {c["name"] for c in data["spec"] if not c["passed"]}
    assert failed and failed <= ONE_PERCENT_BANDS, failed
    assert data["overshoot_pct"] < 10.0
