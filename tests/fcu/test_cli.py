"""The ``fcu`` command: clean stops, persisted parameters, one-line errors."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil


def _fcu(*args: str, **kw: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "fcu", *args], capture_output=True, text=True,
                          timeout=60, check=False, **kw)  # type: ignore[call-overload]


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_ready(proc: subprocess.Popen[str]) -> None:
    """Read stderr until the emulator says it is running (signal handlers installed)."""
    assert proc.stderr is not None
    for _ in range(50):
        line = proc.stderr.readline()
        if not line or "running" in line:
            break
    assert line and "running" in line


def test_duration_lockstep_exits_zero() -> None:
    proc = _fcu("--duration", "0.5", "--speedup", "max", "--mavlink", "none")
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(("args", "match"), [
    (["--law", "pdd"], "unknown control law 'pdd'"),
    (["--plant", "paper", "--gains", "nonlinear"], "is for the nonlinear plant"),
    (["--rate", "0"], "rate must be between"),
    (["--duration", "-1"], "duration must be"),
    (["--mavlink", "tcp:1.2.3.4:5"], ""),
    (["--gains", "/nonexistent.yaml"], "cannot read"),
    (["--seed", "-1"], "--seed must be a non-negative integer"),
])
def test_bad_input_is_one_line_and_exit_2(args: list[str], match: str) -> None:
    proc = _fcu("--duration", "0.1", "--speedup", "max", *args)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and match in proc.stderr
    assert proc.stderr.strip().count("\n") <= 1


def test_bad_params_file_names_every_problem(tmp_path: Path) -> None:
    f = tmp_path / "p.yaml"
    f.write_text("FCU_LAW: 9\nNOPE: 1\n")
    proc = _fcu("--params", str(f), "--duration", "0.1", "--speedup", "max", "--mavlink", "none")
    assert proc.returncode == 2 and "FCU_LAW" in proc.stderr and "NOPE" in proc.stderr
    assert f.read_text() == "FCU_LAW: 9\nNOPE: 1\n"  # nothing recorded is lost


def test_sigterm_stops_cleanly_and_saves_params(tmp_path: Path) -> None:
    f = tmp_path / "params.yaml"
    proc = subprocess.Popen([sys.executable, "-m", "fcu", "--params", str(f), "--law", "pd",
                             "--mavlink", "none", "-v"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_ready(proc)
        time.sleep(0.5)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    saved = yaml.safe_load(f.read_text())
    assert saved["FCU_LAW"] == 1 and len(saved) > 100


def test_params_file_is_loaded_and_a_mavlink_set_is_persisted(tmp_path: Path) -> None:
    f = tmp_path / "params.yaml"
    f.write_text("FCU_LAW: 2\nMIS_TAKEOFF_ALT: 7.5\n")
    port = _free_udp_port()
    proc = subprocess.Popen([sys.executable, "-m", "fcu", "--params", str(f), "--mavlink",
                             f"udpout:127.0.0.1:{port}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
        assert gcs.wait_heartbeat(timeout=10)
        gcs.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
        msg = gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
        assert msg is not None and msg.param_value == pytest.approx(7.5)
        gcs.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 4.0, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
        echo = gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
        assert echo is not None and echo.param_value == pytest.approx(4.0)
        deadline = time.time() + 10
        while time.time() < deadline and yaml.safe_load(f.read_text()).get("MIS_TAKEOFF_ALT") != 4.0:
            time.sleep(0.2)
        assert yaml.safe_load(f.read_text())["MIS_TAKEOFF_ALT"] == 4.0  # persisted while running
        gcs.close()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=20)
    assert proc.returncode == 0
    assert yaml.safe_load(f.read_text())["FCU_LAW"] == 2


def test_instance_offsets_the_api_port_and_the_system_id() -> None:
    from tools.fcu_main import _links, parser

    assert _links(parser().parse_args(["--instance", "3"])) == ["udpout:127.0.0.1:14550",
                                                                "udpout:127.0.0.1:14543"]
    port = _free_udp_port()
    proc = subprocess.Popen([sys.executable, "-m", "fcu", "--instance", "3", "--mavlink",
                             f"udpout:127.0.0.1:{port}", "--duration", "30"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
        hb = gcs.wait_heartbeat(timeout=15)
        assert hb is not None and hb.get_srcSystem() == 4  # PX4 SITL: sysid = instance + 1
        gcs.close()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
    assert proc.returncode == 0
