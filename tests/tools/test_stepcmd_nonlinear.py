"""The shipped nonlinear set meets the §4 envelope over MAVLink, graded by stepcmd.

The emulator runs the nonlinear plant in lockstep (``--speedup max``); stepcmd takes
off, then steps every axis with every law (``--all``: 10° on the angles, 1 m on z) and
grades each step against the paper's spec.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from fcu.laws import Law
from plant.linear import AXES
from tools import stepcmd
from tools.grading import load_spec

ROOT = Path(__file__).resolve().parents[2]
EMULATOR = ["--spawn", "--plant", "nonlinear", "--gains", "nonlinear", "--speedup", "max"]


def _run(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(ROOT / "tools" / "stepcmd"), *args], capture_output=True,
                          text=True, timeout=timeout, check=False)


def test_all_24_steps_pass_over_mavlink(tmp_path: Path) -> None:
    out = tmp_path / "all.json"
    proc = _run("--all", "--json", str(out), *EMULATOR)
    data = json.loads(out.read_text()) if out.exists() else {}
    failed = {f"{a} {law}": [c["name"] for c in r["spec"] if not c["passed"]]
              for a, row in data.items() for law, r in row.items() if not r["passed"]}
    assert proc.returncode == 0, (failed, proc.stderr[-2000:])
    assert "24 of 24 steps passed the spec" in proc.stdout
    assert sorted(data) == sorted(AXES) and all(len(row) == len(Law) for row in data.values())
    assert "not at rest" not in proc.stderr  # every step started from rest


@pytest.mark.parametrize(("axis", "law"), [("roll", Law.PD2_LQR), ("pitch", Law.PID)])
def test_the_tuning_step_of_1_rad_passes_over_mavlink(axis: str, law: Law) -> None:
    proc = _run("--axis", axis, "--law", law.cli, "--amplitude", "57.29577951308232", *EMULATOR)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-2000:]
    assert "verdict: PASS" in proc.stdout


def test_at_rest_needs_the_whole_window_still_and_near() -> None:
    """Regression guard: a hold still drifting inside the band must not count as at rest.

    Drift carried into the step shows as a dip below the lower bound 0.
    """
    amp = 0.2
    t = [k * 0.004 for k in range(100)]  # 0.4 s at 250 Hz
    assert stepcmd.at_rest([(tk, 1e-7) for tk in t], 0.0, amp)
    drifting = [(tk, -3e-4 * amp + 1e-4 * amp * tk) for tk in t]  # in the band, moving 1e-4/s
    assert not stepcmd.at_rest(drifting, 0.0, amp)
    assert not stepcmd.at_rest([(tk, 0.01) for tk in t], 0.0, amp)  # still, but off the setpoint
    assert not stepcmd.at_rest([(tk, 0.0) for tk in t[:50]], 0.0, amp)  # only 0.2 s seen


def test_grade_is_relative_to_the_value_at_the_step() -> None:
    """A pre-step residual of the hold is not graded as part of the step."""
    spec = load_spec("paper")
    samples = [(-0.004, -4e-4), (0.0, -4e-4)] + [(k * 0.004, -4e-4 + min(k * 0.004 / 0.4, 1.0))
                                                   for k in range(1, 751)]
    r = stepcmd.grade("z", "PD", 1.0, 0.0, 0.0, samples, 3.0, spec)
    assert r.y[0] == 0.0 and r.metrics.steady_state_error == pytest.approx(0.0, abs=1e-12)
