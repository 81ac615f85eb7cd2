"""``stepcmd`` end to end against the emulator on loopback."""

from __future__ import annotations

import dataclasses
import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, ClassVar
from xml.etree import ElementTree as ET

import numpy as np
import pytest
import yaml

from fcu.gains import load_gain_set
from fcu.laws import Law
from plant.axes import Axis
from tests.tools.helpers import default_sigint
from tools import ground, stepcmd
from tools import paper_tables as pt
from tools.grading import StepSpec
from tools.ground import GroundError, LinkStats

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
    proc = _run("--all", "--progress", "--json", str(out), "--spawn", "--speedup", "max", timeout=400)
    assert proc.returncode in (0, 1), proc.stderr
    assert "Table 8 — pitch" in proc.stdout and "Table 12" in proc.stdout
    data = json.loads(out.read_text())
    assert sorted(data) == sorted(["roll", "pitch", "yaw", "z"])
    assert all(sorted(row) == sorted(law.label for law in Law) for row in data.values())
    assert "step 24 of 24 (" in proc.stderr and "ETA 0s" in proc.stderr  # progress per step


def test_an_interrupted_all_keeps_the_steps_graded(tmp_path: Path) -> None:
    out = tmp_path / "all.json"
    proc = subprocess.Popen([sys.executable, str(ROOT / "tools" / "stepcmd"), "--all", "--json", str(out),
                             "--spawn", "--speedup", "max"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=default_sigint)
    try:
        deadline = time.monotonic() + 200.0
        while not out.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)
        assert out.exists(), "no step graded"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err
    data = json.loads(out.read_text())
    assert data["roll"] and all(r["axis"] == "roll" for r in data["roll"].values())


def test_module_entry_point_parses() -> None:
    assert stepcmd._parser().parse_args(["--axis", "z"]).amplitude is None


def test_the_step_instant_is_the_vehicles_mark_else_the_first_echo() -> None:
    """Echoes carry the time they are sent; the step instant comes from SP_TIME_MS when sent."""
    echoes = [(1.00, 0.0), (1.02, 0.0), (1.04, 0.1), (1.06, 0.1)]
    assert stepcmd._step_time(echoes, 0.0, 0.1) == 1.04  # no mark (PX4): the first echo, ≤ 20 ms late
    marks = [(0.95, 0.5), (1.03, 0.5), (1.05, 1.027)]  # before the echo: the old setpoint's start
    assert stepcmd._step_time(echoes, 0.0, 0.1, marks) == 1.027
    assert stepcmd._step_time(echoes[:2], 0.0, 0.1, marks) is None


def test_help_lists_spawn_and_says_what_follows_it_goes_to_fcu() -> None:
    proc = _run("--help", timeout=30)
    assert proc.returncode == 0
    text = " ".join(proc.stdout.split())
    assert "--spawn" in text and "Everything after --spawn goes to the spawned fcu" in text
    for option in ("--target-system", "--version", "--quiet", "udpin:127.0.0.1:14540", "udp://[HOST]:PORT"):
        assert option in text


def test_version_is_the_package_s() -> None:
    proc = _run("--version", timeout=30)
    assert proc.returncode == 0 and proc.stdout.strip() == f"stepcmd {stepcmd.cli.version()}"


def test_what_follows_spawn_is_the_emulator_s_even_its_options() -> None:
    argv = ["--axis", "roll", "--spawn", "--plant", "nonlinear", "--speedup", "max"]
    args = stepcmd._parser().parse_args(argv)
    assert args.spawn == ["--plant", "nonlinear", "--speedup", "max"] and args.axis == "roll"


#: How stepcmd opened its links: (url, target_system) each.
Opened = list[tuple[str, int | None]]


class _NoVehicle:
    """Stands in for :class:`tools.ground.GroundLink`: records how it was opened, hears nothing."""

    opened: ClassVar[list[tuple[str, int | None]]] = []

    def __init__(self, url: str, on_sample: Any = None, *, target_system: int | None = None,
                 tlog: Path | None = None) -> None:
        self.opened.append((url, target_system))
        self.stats = LinkStats()

    def wait_heartbeat(self, timeout_s: float, abort: Any = None) -> None:
        raise GroundError("no heartbeat (test)")

    def close(self) -> None:
        pass


@pytest.fixture
def no_vehicle(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, int | None]]:
    _NoVehicle.opened = []
    monkeypatch.setattr(ground, "GroundLink", _NoVehicle)  # stepcmd imports it after parsing
    return _NoVehicle.opened


@pytest.mark.parametrize(("connect", "url"), [
    ([], "udpin:127.0.0.1:14540"),  # the API port, as PX4 SITL and MAVSDK
    (["--connect", "udpin://127.0.0.1:14560"], "udpin:127.0.0.1:14560"),
    (["--connect", "udp://:14541"], "udpin:0.0.0.0:14541"),  # MAVSDK: every interface
    (["--connect", "udpout://127.0.0.1:14580"], "udpout:127.0.0.1:14580"),
])
def test_the_default_connection_is_the_api_port_and_mavsdk_urls_are_accepted(
        no_vehicle: list[tuple[str, int | None]], connect: list[str], url: str) -> None:
    assert stepcmd.main(["--axis", "roll", *connect]) == 2
    assert no_vehicle == [(url, None)]


def test_target_system_is_the_only_vehicle_heard(no_vehicle: list[tuple[str, int | None]]) -> None:
    assert stepcmd.main(["--axis", "roll", "--target-system", "3"]) == 2
    assert no_vehicle == [("udpin:127.0.0.1:14540", 3)]


@pytest.mark.parametrize(("args", "match"), [
    (["--amplitude", "nan"], "--amplitude must be a finite"),
    (["--amplitude", "inf"], "--amplitude must be a finite"),
    (["--duration", "-1"], "--duration"),
    (["--timeout", "-1"], "--timeout"),
    (["--timeout", "nan"], "--timeout"),
    (["--connect", "foo:bar"], "expected one of udpin:HOST:PORT"),
    (["--connect", "udpin:127.0.0.1:x"], "expected one of udpin:HOST:PORT"),
    (["--target-system", "0"], "--target-system: must be 1..255"),
    (["--target-system", "256"], "--target-system: must be 1..255"),
    (["--json", "/nonexistent-dir/r.json"], "--json /nonexistent-dir/r.json: folder"),
    (["--csv", "/tmp"], "--csv /tmp: is a folder"),
    (["--plot", "/nonexistent-dir/r.png"], "--plot"),
    (["--junit", "/nonexistent-dir/r.xml"], "--junit"),
])
def test_bad_arguments_are_one_line_before_connecting(no_vehicle: Opened, args: list[str], match: str,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    assert stepcmd.main(["--axis", "roll", *args, "--spawn", "--speedup", "max"]) == 2
    err = capsys.readouterr().err
    assert no_vehicle == [] and "spawning" not in err  # nothing opened, nothing started
    assert err.count("\n") == 1 and err.startswith("stepcmd: error: ") and match in err
    assert "invalid literal" not in err and "loopback" not in err


def test_a_bad_spec_file_is_refused_before_connecting(no_vehicle: Opened, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bands.yaml"
    bad.write_text("spec: {overshoot_max_pct: [\n")
    assert stepcmd.main(["--axis", "roll", "--spec", str(bad)]) == 2
    assert no_vehicle == [] and "not valid YAML" in capsys.readouterr().err


def _result(axis: str, law: str) -> stepcmd.StepResult:
    t = np.linspace(0.0, 1.0, 11)
    y = 1.0 - np.exp(-10.0 * t)
    spec = StepSpec.paper()
    return stepcmd.grade(axis, law, 1.0, 0.0, 0.0, list(zip(t.tolist(), y.tolist(), strict=True)), 1.0, spec)


def test_all_results_written_so_far_are_on_disk(tmp_path: Path) -> None:
    args = stepcmd._parser().parse_args(["--all", "--json", str(tmp_path / "a.json"), "--csv",
                                         str(tmp_path / "a.csv"), "--junit", str(tmp_path / "a.xml")])
    done = [_result("roll", "PID")]
    stepcmd.write_results(done, args)
    assert json.loads((tmp_path / "a.json").read_text()) == {"roll": {"PID": done[0].to_json()}}
    done.append(_result("pitch", "PD"))
    stepcmd.write_results(done, args)
    assert sorted(json.loads((tmp_path / "a.json").read_text())) == ["pitch", "roll"]
    rows = (tmp_path / "a.csv").read_text().splitlines()[1:]
    assert {row.split(",")[0] for row in rows} == {"roll", "pitch"}
    assert ET.parse(tmp_path / "a.xml").getroot().get("tests") == "2"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "a.json", "a.xml"]  # no partial file left


def test_progress_counts_steps_with_elapsed_and_eta() -> None:
    assert stepcmd.step_progress(1, 24, "roll PID", False, 5.0) == \
        "step 1 of 24 (roll PID): FAIL; elapsed 5s, ETA 1m55s"
