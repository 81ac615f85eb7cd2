"""``stepcmd`` end to end against the emulator on loopback."""

from __future__ import annotations

import dataclasses
import json
import signal
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import pytest
import yaml

from fcu.gains import load_gain_set
from fcu.laws import Law
from plant.axes import Axis
from tools import paper_tables as pt
from tools import stepcmd

ROOT = Path(__file__).resolve().parents[2]


#: The fidelity tests fly the paper's gains with the prefilter on: their responses take
#: 0.25-0.35 s, so 1 % of a time is several loop ticks (the tuned set settles in ~30 ms,
#: where 1 % is a third of a tick).
FIDELITY_SET = dataclasses.replace(load_gain_set("paper"), name="paper-prefilter", prefilter=True)


@pytest.fixture(scope="module")
def fidelity_gains(tmp_path_factory: pytest.TempPathFactory) -> str:
    """:data:`FIDELITY_SET` as a YAML file for ``fcu --gains``."""
    path = tmp_path_factory.mktemp("gains") / "paper_prefilter.yaml"
    path.write_text(yaml.safe_dump(FIDELITY_SET.to_mapping(), sort_keys=False), encoding="utf-8")
    return str(path)


@pytest.fixture(scope="module")
def offline() -> dict[Axis, dict[Law, pt.Cell]]:
    """paper-tables with :data:`FIDELITY_SET`, 1 kHz."""
    return pt.run_all(FIDELITY_SET, rate_hz=1000.0)


def _run(*args: str, timeout: float = 240.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(ROOT / "tools" / "stepcmd"), *args], capture_output=True,
                          text=True, timeout=timeout, check=False)


@pytest.mark.parametrize(("axis", "law"), [("roll", Law.PD), ("pitch", Law.PID), ("yaw", Law.PD),
                                           ("z", Law.PD)])
def test_each_axis_lockstep_matches_offline_within_1pct(tmp_path: Path, offline: Any, fidelity_gains: str,
                                                        axis: str, law: Law) -> None:
    out = tmp_path / "r.json"
    amp = "1" if axis == "z" else "5"
    proc = _run("--axis", axis, "--law", law.cli, "--amplitude", amp, "--json", str(out),
                "--spawn", "--speedup", "max", "--gains", fidelity_gains)
    assert proc.returncode in (0, 1), proc.stderr
    got = json.loads(out.read_text())
    ref = offline[axis][law].metrics
    # Linear plants: a step of any size has the unit step's times.
    assert got["rise_s"] == pytest.approx(ref.rise_s, rel=0.01)
    assert got["settling_s"] == pytest.approx(ref.settling_s, rel=0.01)
    assert got["law"] == law.label and got["axis"] == axis
    assert got["source"] == "vehicle log"  # the vehicle's loop record, in MAVLink's frame on every axis


def test_real_time_fidelity_and_every_output(tmp_path: Path, offline: Any, fidelity_gains: str) -> None:
    files = {k: tmp_path / f"r.{k}" for k in ("json", "csv", "png", "xml")}
    proc = _run("--axis", "roll", "--law", "pd", "--json", str(files["json"]), "--csv", str(files["csv"]),
                "--plot", str(files["png"]), "--junit", str(files["xml"]), "--spawn", "--speedup", "1",
                "--gains", fidelity_gains)
    assert proc.returncode == 0, proc.stderr  # PD roll meets the paper's spec
    assert "verdict: PASS" in proc.stdout and "rise_s" in proc.stdout
    got = json.loads(files["json"].read_text())
    assert got["rise_s"] == pytest.approx(offline["roll"][Law.PD].metrics.rise_s, rel=0.01)
    assert got["settling_s"] == pytest.approx(offline["roll"][Law.PD].metrics.settling_s, rel=0.01)
    assert got["passed"] is True and {c["name"] for c in got["spec"]} >= {"upper envelope", "lower envelope"}
    rows = files["csv"].read_text().splitlines()
    assert rows[0] == "axis,law,t_s,setpoint,response" and len(rows) > 500
    suite = ET.parse(files["xml"]).getroot()
    assert suite.get("tests") == "1" and suite.get("failures") == "0"
    assert files["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_failing_spec_exits_1_with_junit_failure(tmp_path: Path) -> None:
    spec = tmp_path / "tight.yaml"
    spec.write_text(yaml.safe_dump({"overshoot_max_pct": 10, "precision_pct": 1, "tuning": {
        "upper_envelope": {"amplitude": 1.0, "overshoot_pct": 1},
        "lower_envelope": [{"t0": 0.0, "t1": 3.0, "y": 0.99}]}}))  # at 0.99 from t = 0: impossible
    junit = tmp_path / "j.xml"
    proc = _run("--axis", "pitch", "--law", "pd", "--spec", str(spec), "--junit", str(junit),
                "--spawn", "--speedup", "max")
    assert proc.returncode == 1, proc.stderr
    assert "[FAIL] lower envelope" in proc.stdout
    case = ET.parse(junit).getroot().find("testcase")
    assert case is not None and case.find("failure") is not None


def test_no_heartbeat_is_one_line_and_exit_2() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = _run("--axis", "roll", "--connect", f"udpin:127.0.0.1:{port}", "--timeout", "1", timeout=30)
    assert proc.returncode == 2
    assert "stepcmd: error: no heartbeat" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize(("args", "match"), [
    (["--axis", "x"], "invalid choice"),
    ([], "--axis is required"),
    (["--axis", "roll", "--law", "pdd"], "unknown control law"),
    (["--axis", "roll", "--spec", "/nope.yaml"], "cannot read"),
    (["--axis", "roll", "--duration", "0"], "--duration"),
])
def test_usage_errors_exit_2(args: list[str], match: str) -> None:
    proc = _run(*args, "--timeout", "1", timeout=30)
    assert proc.returncode == 2 and match in proc.stderr and "Traceback" not in proc.stderr


def test_against_a_running_emulator_and_law_is_restored(tmp_path: Path) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    params = tmp_path / "p.yaml"
    emu = subprocess.Popen([sys.executable, "-m", "fcu", "--mavlink", f"udpout:127.0.0.1:{port}",
                            "--speedup", "max", "--params", str(params)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        proc = _run("--axis", "yaw", "--law", "pid", "--connect", f"udpin:127.0.0.1:{port}")
        assert proc.returncode in (0, 1), proc.stderr
        assert "law PID" in proc.stdout
    finally:
        emu.send_signal(signal.SIGINT)
        emu.communicate(timeout=30)
    saved = yaml.safe_load(params.read_text())
    assert saved["FCU_LAW"] == int(Law.PD2_LQR)  # switched for the run, restored after
    assert saved["NAV_DLL_ACT"] == 3 and saved["COM_OF_LOSS_T"] == 1.0


def test_all_axes_and_laws_print_the_paper_layout(tmp_path: Path) -> None:
    out = tmp_path / "all.json"
    proc = _run("--all", "--json", str(out), "--spawn", "--speedup", "max", timeout=400)
    assert proc.returncode in (0, 1), proc.stderr
    assert "Table 8 — pitch" in proc.stdout and "Table 12" in proc.stdout
    data = json.loads(out.read_text())
    assert sorted(data) == sorted(["roll", "pitch", "yaw", "z"])
    assert all(sorted(row) == sorted(law.label for law in Law) for row in data.values())


def test_module_entry_point_parses() -> None:
    assert stepcmd._parser().parse_args(["--axis", "z"]).amplitude is None


def test_the_step_instant_is_the_vehicles_mark_else_the_first_echo() -> None:
    """Echoes carry the time they are sent; the step instant comes from SP_TIME_MS when sent."""
    echoes = [(1.00, 0.0), (1.02, 0.0), (1.04, 0.1), (1.06, 0.1)]
    assert stepcmd._step_time(echoes, 0.0, 0.1) == 1.04  # no mark (PX4): the first echo, ≤ 20 ms late
    marks = [(0.95, 0.5), (1.03, 0.5), (1.05, 1.027)]  # before the echo: the old setpoint's start
    assert stepcmd._step_time(echoes, 0.0, 0.1, marks) == 1.027
    assert stepcmd._step_time(echoes[:2], 0.0, 0.1, marks) is None
