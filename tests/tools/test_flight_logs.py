"""A graded step leaves its flight logs: the ULog (read with pyulog) holds the step stepcmd
graded, the .tlog (read with pymavlink) the messages that flew it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from pyulog import ULog

from tests.mavlink_bridge.helpers import read_tlog
from tools.grading import step_metrics

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def graded(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, object], Path]:
    """``stepcmd --axis roll --law pd`` on a spawned ``fcu --log DIR``: its JSON result and DIR."""
    tmp = tmp_path_factory.mktemp("graded")
    out, log_dir = tmp / "r.json", tmp / "log"
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "stepcmd"), "--axis", "roll", "--law", "pd",
                           "--json", str(out), "--spawn", "--speedup", "max", "--log", str(log_dir)],
                          capture_output=True, text=True, timeout=240, check=False)
    assert proc.returncode == 0, proc.stderr
    return json.loads(out.read_text()), log_dir


def test_the_flight_log_holds_the_graded_step(graded: tuple[dict[str, object], Path]) -> None:
    result, log_dir = graded
    (path,) = sorted(log_dir.glob("*/*.ulg"))  # one arming, one log
    ulog = ULog(str(path))
    assert not ulog.file_corruption
    # stepcmd chose the law over MAVLink after arming: the change is in the log.
    laws = [ulog.initial_parameters["FCU_LAW"]] + [v for _, name, v in ulog.changed_parameters
                                                    if name == "FCU_LAW"]
    assert laws[-1] == 1  # PD
    d = ulog.get_dataset("fcu_loop").data
    t = d["timestamp"] / 1e6
    amplitude, t_step = float(result["amplitude"]), float(result["t_step_s"])  # type: ignore[arg-type]
    k = int(np.argmax(np.abs(d["setpoint[0]"] - amplitude) < 1e-6))
    assert t[k] == pytest.approx(t_step, abs=1.5e-3)
    # The log's rows graded as stepcmd graded the ring: the same response.
    window = (t >= t[k]) & (t <= t[k] + 1.0)
    m = step_metrics(t[window] - t[k], d["y[0]"][window], reference=amplitude, y0=float(d["y[0]"][k - 1]),
                     final_value=amplitude)
    assert m.rise_s == pytest.approx(result["rise_s"], rel=0.01)
    assert m.settling_s == pytest.approx(result["settling_s"], rel=0.01)
    # PD: the proportional and derivative terms make u; no feed-forward, integral or state feedback.
    p, dd = d["p[0]"][window].astype(float), d["d[0]"][window].astype(float)
    scale = float(np.max(np.abs(p) + np.abs(dd)))  # the parts cancel: float32 rounding of each
    np.testing.assert_allclose(p + dd, d["u[0]"][window], rtol=0, atol=1e-6 * scale)
    assert not (d["ff[0]"].any() or d["i[0]"].any() or d["sf[0]"].any())
    assert any("OFFBOARD" in m.message for m in ulog.logged_messages)


def test_the_tlog_holds_what_flew_it(graded: tuple[dict[str, object], Path]) -> None:
    _, log_dir = graded
    (path,) = sorted(log_dir.glob("*/*.tlog"))
    seen: dict[str, int] = {}
    arm_acked = False
    for msg in read_tlog(path):
        kind = msg.get_type()
        seen[kind] = seen.get(kind, 0) + 1
        if kind == "COMMAND_ACK" and msg.command == mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            arm_acked = arm_acked or msg.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
    assert seen.get("HEARTBEAT", 0) >= 2 and seen.get("ATTITUDE", 0) > 10
    assert seen.get("SET_ATTITUDE_TARGET", 0) > 0 and seen.get("PARAM_SET", 0) > 0  # received from stepcmd
    assert arm_acked
